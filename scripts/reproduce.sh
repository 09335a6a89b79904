#!/usr/bin/env bash
# Reproduces the paper with RL, training included:
#   1. scripts/reproduce-baselines.sh (fields rebuilt, baselines, docs/results.md);
#   2. trains RL-32, RL-21, RL-321 and RL-21-blocked (configs/rl/*.toml; a run folder that
#      holds a checkpoint is resumed, a finished one is kept), copies each
#      model, model card, config, training log and learning curve to models/;
#   3. evaluates configs/paper.toml into results/paper/ and appends the RL
#      section, ipp's numbers beside the paper's, to docs/results.md.
# A full run takes hours on two cores (see docs/rl.md); it can be stopped
# and started again at any point.
#
# Overrides (for a quick check of the script itself):
#   RL_CONFIGS=dir   folder with rl32.toml, rl21.toml, rl321.toml (default configs/rl)
#   RUNS=dir         run folders (default runs)
#   MODELS=dir       where the trained policies go (default models)
#   PAPER=file       the evaluation config (default configs/paper.toml)
#   SKIP_BASELINES=1 do not rerun step 1
#   SKIP_TRAINING=1  do not train: evaluate the policies already in $MODELS
#   UNTIL=N          train each policy to N environment steps (default 50000);
#                    UNTIL=100000 is the paper's full 100K. A run already past
#                    N exports its newest checkpoint's weights instead.
#   CONFIG_<p>=file, UNTIL_<p>=N   the same for one policy p (rl32, rl21, rl321,
#                    rl21_blocked)
#   IPP_FEATURES=f   cargo features of the ipp build (tch: LibTorch, docs/rl.md)
# The shipped models: RL-32 as the defaults give (flex, 50K steps); RL-21 and
# RL-321 on LibTorch for the full 100K (docs/rl-runs.md), which is
#   IPP_FEATURES=tch CONFIG_rl21=configs/rl/libtorch/rl21.toml UNTIL_rl21=100000 \
#   CONFIG_rl321=configs/rl/libtorch/rl321.toml UNTIL_rl321=100000 \
#   LD_LIBRARY_PATH=<torch>/lib scripts/reproduce.sh
# and RL-21-blocked on flex for the full 100K (UNTIL_rl21_blocked=100000).
set -euo pipefail
cd "$(dirname "$0")/.."
RL_CONFIGS=${RL_CONFIGS:-configs/rl}
RUNS=${RUNS:-runs}
MODELS=${MODELS:-models}
PAPER=${PAPER:-configs/paper.toml}
UNTIL=${UNTIL:-50000}
cargo build --release -q -p ipp-runner ${IPP_FEATURES:+--features "$IPP_FEATURES"}
IPP=./target/release/ipp

if [ -z "${SKIP_BASELINES:-}" ]; then
  scripts/reproduce-baselines.sh
fi

mkdir -p "$MODELS"
for p in rl32 rl21 rl321 rl21-blocked; do
  [ -n "${SKIP_TRAINING:-}" ] && break
  run="$RUNS/$p"
  cfg_var="CONFIG_${p//-/_}"
  until_var="UNTIL_${p//-/_}"
  until=${!until_var:-$UNTIL}
  if [ -f "$run/latest" ]; then
    "$IPP" train --resume "$run" --until "$until"
  else
    "$IPP" train --config "${!cfg_var:-$RL_CONFIGS/$p.toml}" --out "$run" --until "$until"
  fi
  cp "$run/model.bpk" "$MODELS/$p.bpk"
  cp "$run/model.json" "$MODELS/$p.json"
  cp "$run/config.toml" "$MODELS/$p.toml"
  cp "$run/train.csv" "$MODELS/$p.train.csv"
  cp "$run/validation.csv" "$MODELS/$p.validation.csv"
  cp "$run/learning_curve.png" "$MODELS/$p.learning_curve.png"
  cp "$run/train.log" "$MODELS/$p.train.log"
  cp "$run/validation_baselines.csv" "$MODELS/$p.validation_baselines.csv"
done

OUT=results/paper
mkdir -p "$OUT"
"$IPP" eval --config "$PAPER" --out "$OUT" | tail -n 1 > "$OUT/wall.txt"
mkdir -p docs/img/paper
cp "$OUT"/fig*.png docs/img/paper/
cp "$MODELS"/rl21.learning_curve.png docs/img/paper/fig4b_learning_rl21.png

col() { # col FILE METHOD COLUMN -> value
  awk -F, -v m="$2" -v c="$3" 'NR==1{for(i=1;i<=NF;i++) if($i==c) k=i; next} $1==m{print $k}' "$1"
}
S="$OUT/summary.csv"
r() { col "$S" "$1" rmse_mean; }
d() { col "$S" "$1" distance_mean; }
f() { awk -v x="$1" -v n="$2" 'BEGIN{printf "%." n "f", x}'; }
verdict() { awk "BEGIN{print ($1) ? \"holds\" : \"does not hold\"}"; }
p32gs=$(col "$S" RL-32 p_rmse_vs_GS)
cut32=$(awk -v a="$(d RL-32)" -v b="$(d GS)" 'BEGIN{printf "%.1f", 100*(1-a/b)}')
p21ls2=$(col "$S" RL-21 p_rmse_vs_LS-2)
first_ls2=$(awk -F, '$1=="RL-21" && $2=="LS-2"{print $3}' "$OUT/cf_comparison/first_decision.csv")
cf15=$(awk -F, '$1==15' "$OUT/cf_test.csv")
cfrow() { awk -F, -v s="$1" -v c="$2" '$1==s{print $c}' "$OUT/cf_test.csv"; }

# Training time: per process (a resume starts one), the seconds to its last
# checkpoint; work after a process's last checkpoint was redone.
train_hours() {
  awk '/ resumed from | started;/{t+=last; last=0} / checkpoint /{sub(/.*, \+/,""); last=$1}
       END{printf "%.2f", (t+last)/3600}' "$1"
}
trained_rows() {
  for p in rl32 rl21 rl321; do
    steps=$(awk -F'[:,]' '/"timesteps"/{gsub(/ /,"",$2); print $2}' "$MODELS/$p.json")
    grads=$(awk -F'[:,]' '/"gradient_steps"/{gsub(/ /,"",$2); print $2}' "$MODELS/$p.json")
    val=$(awk -F, -v s="$steps" '$1==s{printf "%.3f at %.1f", $4, $5}' "$MODELS/$p.validation.csv")
    refs=$(awk -F, 'NR>1{printf "%s%s %.3f at %.1f", sep, $1, $2, $3; sep="; "}' "$MODELS/$p.validation_baselines.csv")
    echo "| ${p/rl/RL-} | $steps | $grads | $(train_hours "$MODELS/$p.train.log") | $val | $refs |"
  done
}

# Drop an earlier RL section, then append this one.
awk '/^# Results: the paper with RL/{exit} {print}' docs/results.md > docs/results.md.tmp
mv docs/results.md.tmp docs/results.md
{
cat <<MD
# Results: the paper with RL

*Generated by \`scripts/reproduce.sh\`; do not edit by hand.*

Setup (\`$PAPER\`): every baseline above, the trained RL-32, RL-21 and
RL-321 (\`$MODELS/\`, each trained by the config beside it, \`$MODELS/<policy>.toml\`, on the train split
less 12 validation fields; learning curves in \`$MODELS/*.learning_curve.png\`)
acting greedily, and CF-21, which draws LS-2 / LS-1 with RL-21's pooled
action frequencies on these test fields. 3 runs per field, paired t-tests
over the 120 per-field means.

$(tail -n 1 "$OUT/wall.txt")

Trained policies (backend and threads: each policy's \`$MODELS/<policy>.train.log\`; validation: greedy final RMSE at
distance on each policy's 12 held-out train fields, 3 noise seeds, beside
each of its actions alone on the same fields and seeds):

| policy | steps | gradient steps | training time (h) | validation at the end | its actions alone |
| --- | --- | --- | --- | --- | --- |
$(trained_rows)

$(cat "$OUT/summary.md")

## The paper's claims

| claim | paper | ipp | verdict |
| --- | --- | --- | --- |
| RL-32 as accurate as GS (paired p > .05, or significantly more accurate) | equivalent | RMSE $(f "$(r RL-32)" 3) vs $(f "$(r GS)" 3), p = $(f "$p32gs" 3) | $(verdict "$p32gs > 0.05 || $(r RL-32) < $(r GS)") |
| RL-32 travels at least 15% less than GS | 19% less | $cut32% less | $(verdict "$cut32 >= 15") |
| RL-21 as accurate as LS-2 with less travel | yes | RMSE $(f "$(r RL-21)" 3) vs $(f "$(r LS-2)" 3) (p = $(f "$p21ls2" 3)), distance $(f "$(d RL-21)" 1) vs $(f "$(d LS-2)" 1) | $(verdict "$p21ls2 > 0.05 && $(d RL-21) < $(d LS-2)") |
| RL-321 less accurate than LS-3 (the paper: below it) | yes | RMSE $(f "$(r RL-321)" 3) vs $(f "$(r LS-3)" 3), p = $(f "$(col "$S" RL-321 p_rmse_vs_LS-3)" 3) | $(verdict "$(r RL-321) > $(r LS-3)") |
| RL-21 always picks LS-2 at the first decision (10 runs) | always | $(f "$first_ls2" 3) of episodes | $(verdict "$first_ls2 >= 0.999") |
| RL-21 more accurate than CF-21 (10 runs, Welch) | .400 (+-.006) vs .415 (+-.014), t(18) = 2.976, p = .011 | $(f "$(cfrow 15 3)" 3) (+-$(f "$(cfrow 15 4)" 3)) vs $(f "$(cfrow 15 6)" 3) (+-$(f "$(cfrow 15 7)" 3)), t($(f "$(cfrow 15 9)" 1)) = $(f "$(cfrow 15 8)" 3), p = $(f "$(cfrow 15 10)" 3) | $(verdict "$(cfrow 15 10) < 0.05 && $(cfrow 15 3) < $(cfrow 15 6)") |
| ... after 13 and 14 samples | p = .001, .002 | p = $(f "$(cfrow 13 10)" 3), $(f "$(cfrow 14 10)" 3) | $(verdict "$(cfrow 13 10) < 0.05 && $(cfrow 14 10) < 0.05") |

Figures: \`docs/img/paper/fig1_episode.png\` (Fig. 1), \`fig3_curves.png\`,
\`fig3_final.png\` (Fig. 3), \`fig4a_tradeoff.png\` (Fig. 4a),
\`fig4b_learning_rl21.png\` (Fig. 4b), \`fig5_actions_rl-21_10runs.png\`
(Fig. 5, the 10 runs of the CF comparison; data in
\`results/paper/cf_comparison/actions.csv\`; \`fig5_actions_<policy>.png\`:
each policy over the 3 runs of the table).

![Fig. 1](img/paper/fig1_episode.png)
![Fig. 5](img/paper/fig5_actions_rl-21_10runs.png)
![Fig. 4b](img/paper/fig4b_learning_rl21.png)
MD
} >> docs/results.md
echo "docs/results.md: RL section appended (${cf15:+CF test: $cf15})"

# The headroom section (oracles, the CF frontier, the belief rollout), then
# the generalisation section (blocked split, humidity, sensor noise), then
# the maps from a prior.
scripts/reproduce-headroom.sh
scripts/reproduce-generalisation.sh
scripts/reproduce-prior.sh
