#!/usr/bin/env bash
# Beyond the paper (the non-myopic issue): selectors trained on the
# improvement reward, 3 training seeds over {LS-2, LS-1} and one over
# {LS-3, LS-2, LS-1}, evaluated by configs/beyond.toml into results/beyond/
# (a few minutes on two cores); copies its figure and the seeds' learning
# bands to docs/img/beyond/ and replaces the "# Beyond the paper" section of
# docs/results.md (keeping the others).
#   TRAIN=1      first run the sweeps configs/sweeps/beyond-rl21.toml and
#                beyond-rl321.toml (8 runs of 100K steps, about 25 min each
#                on one core here; resumable) and export them to models/beyond/
#   EXPORT=1     only export finished runs/sweeps/beyond-*/ to models/beyond/
#   SKIP_EVAL=1  use results/beyond/ as it is
#   IPP=PATH     the ipp binary (default: built with cargo, release)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=results/beyond
M=models/beyond
mkdir -p results docs/img/beyond
if [[ -z "${IPP:-}" ]]; then
  cargo build --release -q -p ipp-runner
  IPP=target/release/ipp
fi
# Runs: sweep folder, point, model stem, method in configs/beyond.toml.
POINTS="beyond-rl21 seed-0_lambda-0 rl21-l0 RL-21-l0-s0
beyond-rl21 seed-1_lambda-0 rl21-l0-seed1 RL-21-l0-s1
beyond-rl21 seed-2_lambda-0 rl21-l0-seed2 RL-21-l0-s2
beyond-rl21 seed-0_lambda-0.05 rl21-l005 RL-21-l0.05-s0
beyond-rl21 seed-1_lambda-0.05 rl21-l005-seed1 RL-21-l0.05-s1
beyond-rl21 seed-2_lambda-0.05 rl21-l005-seed2 RL-21-l0.05-s2
beyond-rl321 lambda-0 rl321-l0 RL-321-l0-s0
beyond-rl321 lambda-0.05 rl321-l005 RL-321-l0.05-s0"
if [[ -n "${TRAIN:-}" ]]; then
  for s in beyond-rl21 beyond-rl321; do
    "$IPP" sweep --config "configs/sweeps/$s.toml" --jobs "$(nproc)"
  done
fi
if [[ -n "${TRAIN:-}${EXPORT:-}" ]]; then
  mkdir -p "$M"
  while read -r sweep point stem _; do
    run="runs/sweeps/$sweep/$point"
    [[ -f "$run/model.json" ]] || { echo "$run: not finished" >&2; exit 1; }
    for f in model.bpk:bpk model.json:json config.toml:toml validation.csv:validation.csv \
             validation_baselines.csv:validation_baselines.csv train.log:train.log; do
      cp "$run/${f%%:*}" "$M/$stem.${f##*:}"
    done
    if [[ "$stem" != *-seed* ]]; then # the seed-0 runs: every log and curve
      cp "$run/train.csv" "$M/$stem.train.csv"
      cp "$run/learning_curve.png" "$M/$stem.learning_curve.png"
    fi
  done <<< "$POINTS"
  for s in beyond-rl21 beyond-rl321; do
    "$IPP" sweep report "runs/sweeps/$s" > /dev/null
    cp "runs/sweeps/$s/report_settings.csv" "$M/$s.validation_settings.csv"
  done
  for png in runs/sweeps/beyond-rl21/report_curve_*.png; do # the 3-seed bands
    cp "$png" "docs/img/beyond/beyond-rl21.$(basename "$png")"
  done
fi
if [[ -z "${SKIP_EVAL:-}" ]]; then
  { /usr/bin/time -f "configs/beyond.toml: %e s wall on $(nproc) cores" \
      "$IPP" eval --config configs/beyond.toml --out "$OUT"; } 2> "$OUT.time" > "$OUT.log" \
    || { cat "$OUT.time" "$OUT.log" >&2; exit 1; }
  mv "$OUT.time" "$OUT/wall.txt"
fi
H="$OUT/headroom.csv"
cp "$OUT/fig_headroom.png" docs/img/beyond/fig_beyond.png
cp "$H" "$M/test.csv" # every seed's test-split results beside the weights
col() { # col METHOD COLUMN -> value
  awk -F, -v m="$1" -v c="$2" 'NR==1{for(i=1;i<=NF;i++) if($i==c) k=i; next} $1==m{print $k}' "$H"
}
fmt() { awk -v x="$1" -v f="$2" 'BEGIN{printf f, x}'; }
at() { echo "$(fmt "$(col "$1" rmse_mean)" %.3f) at $(fmt "$(col "$1" distance_mean)" %.0f) cells"; }
gap() { awk -v a="$(col "$1" rmse_mean)" -v b="$(col "$1" frontier_rmse_at_distance)" 'BEGIN{printf "%+.3f", a-b}'; }
pl() { fmt "$(col "$1" p_rmse_vs_LS-2)" %.3g; }
pf() { fmt "$(col "$1" p_rmse_vs_frontier)" %.3g; }
# The goal, for a group (the mean over training seeds): lower RMSE than LS-2
# (paired p < .01) at no more distance than LS-2, and below the CF frontier
# at its own distance (paired p < .01).
goal() {
  awk -v r="$(col "$1" rmse_mean)" -v d="$(col "$1" distance_mean)" \
      -v p="$(col "$1" p_rmse_vs_LS-2)" -v f="$(col "$1" frontier_rmse_at_distance)" \
      -v pf="$(col "$1" p_rmse_vs_frontier)" \
      -v r2="$(col LS-2 rmse_mean)" -v d2="$(col LS-2 distance_mean)" 'BEGIN{
    ok = (r < r2 && p < 0.01 && d <= d2 && r < f && pf < 0.01);
    printf "RMSE %+.4f against LS-2 (%s, p = %.3g), distance %+.1f cells, %+.4f against the frontier at its distance (p = %.3g): the goal is %s",
      r - r2, r < r2 ? "lower" : "higher", p, d - d2, r - f, pf, ok ? "**reached**" : "**not reached**" }'
}
last() { tail -n 1 "$1" | awk -F, '{printf "%.4f @ %.1f", $4, $5}'; }
base() { awk -F, -v p="$2" '$1 == p {printf "%.4f @ %.1f", $2, $3}' "$1"; }
wall() { awk '/finished at/ {gsub(/[^0-9]/, "", $3); s=$3} END{printf "%.0f", s/60}' "$1"; }
seedrows() {
  while read -r _ _ stem m; do
    echo "| $m | $(last "$M/$stem.validation.csv") | $(base "$M/$stem.validation_baselines.csv" LS-2) | $(base "$M/$stem.validation_baselines.csv" LS-1) | $(fmt "$(col "$m" rmse_mean)" %.4f) @ $(fmt "$(col "$m" distance_mean)" %.1f) | $(pl "$m") | $(gap "$m") | $(pf "$m") | $(wall "$M/$stem.train.log") |"
  done <<< "$POINTS"
}
grp() { # mean +- sd over seeds
  echo "| $1 | $(fmt "$(col "$1" members)" %d) | $(fmt "$(col "$1" rmse_mean)" %.4f) +- $(fmt "$(col "$1" rmse_sd_members)" %.4f) | $(fmt "$(col "$1" distance_mean)" %.1f) +- $(fmt "$(col "$1" distance_sd_members)" %.1f) | $(pl "$1") | $(gap "$1") | $(pf "$1") |"
}
awk -v h="# Beyond the paper" '/^# /{skip=(index($0, h) == 1)} !skip{print}' docs/results.md > docs/results.md.tmp
mv docs/results.md.tmp docs/results.md
{
cat <<MD
# Beyond the paper: non-myopic rewards and several training seeds

*Generated by \`scripts/reproduce-beyond.sh\`; do not edit by hand.*

The paper's reward is myopic (its optimum is the one-step oracle, no
better than LS-2; see "Headroom"). The selectors here are trained on the
\`improvement\` reward instead: each step pays the RMSE reduction as a
fraction of the RMSE after the seeds, minus lambda x the step's travel in
grid diagonals, so the undiscounted return (gamma = 1) is the episode's
normalised error reduction minus the priced travel. lambda = 0 (travel is
free) and lambda = 0.05: the slope of the chord between LS-1 and LS-2 on
the train split (\`scripts/choose-lambda.sh\`: LS-2 gains 0.091 of the RMSE
after the seeds over LS-1 for 1.935 more diagonals, lambda = 0.047,
rounded), the price at which the two planners earn the same return, so
only beating the chord pays. Configs: \`configs/rl/beyond/\` (a smaller
network than the paper's, 8x faster to train here; 100K steps), trained
by \`configs/sweeps/beyond-rl21.toml\` (3 training seeds) and
\`beyond-rl321.toml\` (one). Selection rule, stated in every config before
the runs ended: the final weights; validation only reports. All weights
are in \`models/beyond/\`, every seed's validation curve beside them and
their test results in \`models/beyond/test.csv\`.

Evaluation (\`configs/beyond.toml\`): the 120 test fields, 3 runs each;
paired t-tests over fields against LS-2 and against the CF frontier over
{LS-2, LS-1} interpolated at the method's own distance. A "3 seeds" row
averages its seeds' per-field results (its tests are those of the mean
over training seeds) and gives the seeds' standard deviation.

$(cat "$OUT/wall.txt" 2>/dev/null || true)

$(cat "$OUT/headroom.md")

![beyond](img/beyond/fig_beyond.png)

Per training seed (validation: the run's 12 validation fields, drawn by
its seed, x 3 runs, final weights, \`final RMSE @ distance\`, with LS-2 and
LS-1 on the same fields; test: the 120 test fields x 3 runs):

| policy | validation | LS-2 there | LS-1 there | test | p vs LS-2 | vs frontier | p vs frontier | wall (min) |
| --- | --- | --- | --- | --- | --- | --- | --- | --- |
$(seedrows)

Mean +- sd over training seeds (test):

| selector | seeds | final RMSE | distance | p vs LS-2 | vs frontier | p vs frontier |
| --- | --- | --- | --- | --- | --- | --- |
$(grp "RL-21-l0 (3 seeds)")
$(grp "RL-21-l0.05 (3 seeds)")
$(grp "RL-21-l0-s0 (3 streams)")

The last row is a control: the seed-0 weights of RL-21-l0 under three
method names, whose planner RNG streams (LS tie-breaks) differ; its sd is
the evaluation's own spread, to set beside the training seeds' sd.

Learning curves (validation, each seed and mean +- sd):
![rl21 lambda 0](img/beyond/beyond-rl21.report_curve_0.png)
![rl21 lambda 0.05](img/beyond/beyond-rl21.report_curve_1.png)

Readings (every number above, from \`$H\`):

- LS-2: $(at LS-2); LS-1: $(at LS-1); the CF frontier between them, e.g.
  $(at "CF p=0.5") (p = 0.5).
- The goal (a selector over {LS-2, LS-1}, the mean over its training
  seeds, with lower RMSE than LS-2 at p < .01, no more distance, and
  below the CF frontier at its distance at p < .01):
  RL-21-l0 at $(at "RL-21-l0 (3 seeds)"): $(goal "RL-21-l0 (3 seeds)").
  RL-21-l0.05 at $(at "RL-21-l0.05 (3 seeds)"): $(goal "RL-21-l0.05 (3 seeds)").
- Seeds against evaluation noise: the training seeds' sd (RMSE, distance)
  is $(fmt "$(col "RL-21-l0 (3 seeds)" rmse_sd_members)" %.4f), $(fmt "$(col "RL-21-l0 (3 seeds)" distance_sd_members)" %.1f) at lambda 0 and
  $(fmt "$(col "RL-21-l0.05 (3 seeds)" rmse_sd_members)" %.4f), $(fmt "$(col "RL-21-l0.05 (3 seeds)" distance_sd_members)" %.1f) at lambda 0.05, against
  $(fmt "$(col "RL-21-l0-s0 (3 streams)" rmse_sd_members)" %.4f), $(fmt "$(col "RL-21-l0-s0 (3 streams)" distance_sd_members)" %.1f) for one policy under three
  evaluation streams: the seeds learn different trade-offs (distance),
  each near the frontier. The validation bands mix the seeds' own
  validation fields (drawn by the seed), so their width is mostly the
  fields'; the test rows are the comparable ones.
- Over {LS-3, LS-2, LS-1}: RL-321-l0 at $(at RL-321-l0-s0) (p = $(pl RL-321-l0-s0)
  vs LS-2), RL-321-l0.05 at $(at RL-321-l0.05-s0) (p = $(pl RL-321-l0.05-s0)); LS-3 at $(at LS-3).
- The paper's reward, same fields: RL-21 at $(at RL-21), RL-321 at
  $(at RL-321). The belief rollout, which plans with the samples only:
  BR-21 at $(at BR-21), BR-21-d at $(at BR-21-d).
- The bound: the truth-aware rollout over {LS-2, LS-1} reaches
  $(at Oracle-rollout-21), $(gap Oracle-rollout-21) from the frontier. The
  selectors' $(gap "RL-21-l0 (3 seeds)") (lambda 0) and $(gap "RL-21-l0.05 (3 seeds)")
  (lambda 0.05) are a small part of it, and BR-21 (no truth) is no
  closer. These runs do not say whether a larger network, more steps or a
  richer observation would take more; they say that on the paper's
  observation, 100K steps and this network, the non-myopic reward moves
  the learned selector along the frontier (lambda sets where) rather
  than below it.

Earlier attempts, not evaluated on the test split (validation only; kept
for the record): the paper's network on the same reward
(\`configs/rl/beyond/rl21-improvement-l0.toml\`, seed 21) reached 14 868
of its 100K steps in 1 h 40 min beside other work before it was stopped;
at 10 008 steps it validated at 0.6150 @ 164.9 against LS-2 0.5657 @
194.7 and LS-1 0.6706 @ 114.0 on its validation fields. A 5000-step sweep
of it (\`configs/sweeps/rl21-improvement-short.toml\`, seed 22) gave 0.511
@ 151 at lambda 0 and 0.696 @ 114 at lambda 0.5 (LS-1's behaviour: 0.5 is
ten times the chord's slope) against LS-2 0.493 @ 202 and LS-1 0.585 @ 115.
At 139 s per 1500 steps on one core against 16.7 s for the smaller
network, 100K steps of the paper's network take about 2.6 h a run here,
which is why the runs above use the smaller one.
MD
} >> docs/results.md
echo "docs/results.md: beyond section replaced"
