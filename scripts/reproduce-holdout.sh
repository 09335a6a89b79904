#!/usr/bin/env bash
# Real readings (the held-out motes issue): builds the held-out dataset
# (scripts/build-holdout.sh), evaluates configs/holdout/*.toml on it into
# results/holdout/<config>/ (every map scored on its grid and at the held-out
# motes: motes.csv), and replaces the "# Real readings" section of
# docs/results.md with both RMSEs side by side, the floor, the belief issue's
# paired comparisons at real readings (ipp compare) and the table of which
# claims hold at real readings.
#   SKIP_EVAL=1   use results/holdout/ as it is
#   IPP=PATH      the ipp binary (default: built with cargo, release)
set -euo pipefail
cd "$(dirname "$0")/.."
BASE=results/holdout
SPLITS=(blocked random)
BELIEFS=(ordinary drift learned)
OTHER_SEEDS=(2 3 4)
mkdir -p "$BASE"
if [[ -z "${IPP:-}" ]]; then
  cargo build --release -q -p ipp-runner
  IPP=target/release/ipp
fi
export IPP
run() { # run CONFIG-NAME
  local out="$BASE/$1"
  { /usr/bin/time -f "configs/holdout/$1.toml: %e s wall on $(nproc) cores" \
      "$IPP" eval --config "configs/holdout/$1.toml" --out "$out"; } 2> "$out.time" > "$out.log" \
    || { cat "$out.time" "$out.log" >&2; exit 1; }
  mv "$out.time" "$out/wall.txt"
}
if [[ -z "${SKIP_EVAL:-}" ]]; then
  { /usr/bin/time -f "%e" scripts/build-holdout.sh > "$BASE/build.log"; } 2> "$BASE/build.time"
  for s in "${SPLITS[@]}"; do for b in "${BELIEFS[@]}"; do run "$s-$b"; done; done
  for s in "${SPLITS[@]}"; do run "claims-$s"; done
  # Other held-out sets (StdRng(2..4)): how much the choice moves the floor.
  for seed in "${OTHER_SEEDS[@]}"; do
    d="$BASE/seed-$seed"; mkdir -p "$d"
    sed "s/holdout = { motes = 10, seed = 1 }/holdout = { motes = 10, seed = $seed }/" \
      configs/dataset/intel-lab-holdout.toml > "$d/dataset.toml"
    "$IPP" dataset build --config "$d/dataset.toml" --out "$d/dataset" > "$d/build.log"
    for b in ordinary learned; do
      sed "s|datasets/intel-lab-holdout|$d/dataset|" "configs/holdout/blocked-$b.toml" > "$d/blocked-$b.toml"
      "$IPP" eval --config "$d/blocked-$b.toml" --out "$d/blocked-$b" > "$d/blocked-$b.log"
    done
  done
fi

col() { awk -F, -v m="$2" -v c="$3" 'NR==1{for(i=1;i<=NF;i++) if($i==c) k=i; next} $1==m{print $k}' "$1"; }
S() { col "$BASE/$1/summary.csv" "$2" "$3"; }
M() { col "$BASE/$1/motes.csv" "$2" "$3"; }
f3() { awk -v x="$1" 'BEGIN{printf "%.3f", x}'; }
cell() { # cell CONFIG METHOD -> "grid / motes @ distance"
  echo "$(f3 "$(M "$1" "$2" rmse_mean)") / $(f3 "$(M "$1" "$2" mote_rmse_mean)") @ $(awk -v x="$(S "$1" "$2" distance_mean)" 'BEGIN{printf "%.0f", x}')"
}
yes() { awk "BEGIN{print ($1) ? \"holds\" : \"does not hold\"}"; }
# "not significantly worse than": lower RMSE, or p >= .05 (grid: summary.csv;
# motes: motes.csv).
asgood() { echo "!($(S "$1" "$2" rmse_mean) > $(S "$1" "$3" rmse_mean) && $(S "$1" "$2" "p_rmse_vs_$3") < 0.05)"; }
asgood_m() { echo "!($(M "$1" "$2" mote_rmse_mean) > $(M "$1" "$3" mote_rmse_mean) && $(M "$1" "$2" "p_mote_rmse_vs_$3") < 0.05)"; }
better() { echo "$(S "$1" "$2" rmse_mean) < $(S "$1" "$3" rmse_mean) && $(S "$1" "$2" "p_rmse_vs_$3") < 0.05"; }
better_m() { echo "$(M "$1" "$2" mote_rmse_mean) < $(M "$1" "$3" mote_rmse_mean) && $(M "$1" "$2" "p_mote_rmse_vs_$3") < 0.05"; }
# cmp A_DIR:METHOD B_DIR:METHOD KEY -> a number from ipp compare's JSON line
cmpj() { "$IPP" compare "$BASE/$1" "$BASE/$2" | tail -n 1 | python3 -c "import json,sys; print(json.load(sys.stdin)['$3'])"; }
across() { # across A B -> "holds"/"does not hold" for grid and motes: A below B, paired p < .01
  local g m
  g=$(yes "$(cmpj "$1" "$2" rmse_a) < $(cmpj "$1" "$2" rmse_b) && $(cmpj "$1" "$2" p_rmse) < 0.01")
  m=$(yes "$(cmpj "$1" "$2" mote_rmse_a) < $(cmpj "$1" "$2" mote_rmse_b) && $(cmpj "$1" "$2" p_mote_rmse) < 0.01")
  echo "$g|$m"
}

claims() { # claims SPLIT -> one "grid|motes" line per claim
  local c="claims-$1"
  local gs_d ls2_d rl32_d rl21_d
  gs_d=$(S "$c" GS distance_mean); ls2_d=$(S "$c" LS-2 distance_mean)
  rl32_d=$(S "$c" RL-32 distance_mean); rl21_d=$(S "$c" RL-21 distance_mean)
  echo "$(yes "$(asgood "$c" LS-2 GS) && $ls2_d < $gs_d")|$(yes "$(asgood_m "$c" LS-2 GS) && $ls2_d < $gs_d")"
  echo "$(yes "$(asgood "$c" LS-3 GS)")|$(yes "$(asgood_m "$c" LS-3 GS)")"
  echo "$(yes "$(asgood "$c" RL-32 GS) && $rl32_d <= 0.85 * $gs_d")|$(yes "$(asgood_m "$c" RL-32 GS) && $rl32_d <= 0.85 * $gs_d")"
  echo "$(yes "$(asgood "$c" RL-21 LS-2) && $rl21_d < $ls2_d")|$(yes "$(asgood_m "$c" RL-21 LS-2) && $rl21_d < $ls2_d")"
  echo "$(yes "$(better "$c" RL-21 CF-21)")|$(yes "$(better_m "$c" RL-21 CF-21)")"
  echo "$(across "$1-learned:Design" "$1-drift:LS-2")"
  echo "$(across "$1-learned:LS-2" "$1-drift:LS-2")"
  echo "$(across "$1-drift:LS-2" "$1-ordinary:LS-2")"
  echo "$(yes "$(better "$1-learned" Design LS-2)")|$(yes "$(better_m "$1-learned" Design LS-2)")"
}
CLAIMS=("LS-2 as accurate as GS with less travel (the paper)"
  "LS-3 as accurate as GS (the paper)"
  "RL-32 as accurate as GS, at least 15% less travel (the paper)"
  "RL-21 as accurate as LS-2 with less travel (the paper)"
  "RL-21 more accurate than CF-21, paired p < .05 (the paper)"
  "Design on the learned belief below LS-2 on the drift belief, paired p < .01 (the belief issue)"
  "LS-2 on the learned belief below LS-2 on the drift belief, p < .01"
  "LS-2 on the drift belief below LS-2 on ordinary kriging, p < .01 (the prior)"
  "Design below LS-2, both on the learned belief, p < .05")

METHODS=(Rand GS LS-1 LS-2 LS-3 GS-TSP "CF p=0.5" Design)
FLOOR="Truth grid (floor)"
python_ids() { python3 -c "import json; h=json.load(open('datasets/intel-lab-holdout/meta.json'))['holdout']; print(', '.join(map(str, h['ids'])))"; }

awk -v h="# Real readings" '/^# /{skip=(index($0, h) == 1)} !skip{print}' docs/results.md > docs/results.md.tmp
mv docs/results.md.tmp docs/results.md
{
cat <<MD
# Real readings: every map scored at held-out motes

*Generated by \`scripts/reproduce-holdout.sh\`; do not edit by hand.*

Every truth grid is ordinary kriging of the motes' readings at one
snapshot, so grid RMSE measures how well a map reproduces that
interpolation, not the room. Here 10 of the 50 motes (ids $(python_ids);
drawn by \`StdRng(1)\`, \`configs/dataset/intel-lab-holdout.toml\`) are held
out: every train and test grid is rebuilt from the other 40 exactly as
the shipped fields are (\`scripts/build-holdout.sh\`, $(cat "$BASE/build.time" 2>/dev/null || echo "?") s), every
belief is learned from the rebuilt training grids, and the held-out
readings are used by nothing but the score: each final map is read at
each held-out mote by bilinear interpolation of its four cells
(\`ipp_eval::bilinear\`) and compared with the mote's reading at that
snapshot (RMSE over the 10 motes per episode, mean over 3 runs per
field, then mean over the 120 test fields of a split). **The floor** is the
truth grid itself read the same way: no map that reproduces the grids
can pass it. Cells: grid RMSE / RMSE at the held-out motes @ mean
distance (cells); \`motes.csv\` in each results folder has the standard
errors and the paired p-values.

$(for f in "$BASE"/*/wall.txt; do echo "- $(cat "$f")"; done)

MD
for s in "${SPLITS[@]}"; do
  echo "## Split: $s"
  echo
  echo "| method | ordinary kriging | drift (mean + 1 PC) | learned GP |"
  echo "| --- | --- | --- | --- |"
  for m in "${METHODS[@]}"; do
    printf '| %s |' "$m"
    for b in "${BELIEFS[@]}"; do printf ' %s |' "$(cell "$s-$b" "$m")"; done
    echo
  done
  printf '| %s |' "$FLOOR"
  for b in "${BELIEFS[@]}"; do printf ' 0 / %s |' "$(f3 "$(M "$s-$b" "$FLOOR" mote_rmse_mean)")"; done
  echo
  echo
  echo "The belief issue's comparison at real readings:"
  echo
  echo "- \`ipp compare\`: $("$IPP" compare "$BASE/$s-learned:Design" "$BASE/$s-drift:LS-2" | head -n 1)"
  echo "- \`ipp compare\`: $("$IPP" compare "$BASE/$s-learned:Design" "$BASE/$s-ordinary:LS-2" | head -n 1)"
  echo
done
cat <<MD
## Do the claims hold at real readings?

The paper's claims on \`configs/holdout/claims-<split>.toml\` (the
generalisation configs on the held-out dataset; the RL policies are the
shipped ones, trained on grids kriged from every mote, so their training
snapshots' grids saw the held-out motes, though no test snapshot did),
and the beyond results on the belief configs above, each judged on grid
RMSE and at the held-out motes (the same test, the other score).

| claim | random: grid | random: motes | blocked: grid | blocked: motes |
| --- | --- | --- | --- | --- |
$(mapfile -t r < <(claims random); mapfile -t b < <(claims blocked)
for i in "${!CLAIMS[@]}"; do
  echo "| ${CLAIMS[$i]} | ${r[$i]%%|*} | ${r[$i]##*|} | ${b[$i]%%|*} | ${b[$i]##*|} |"
done)

## How much the held-out set moves the floor

The blocked split again with three other sets of 10 held-out motes
(\`StdRng(2)\` to \`StdRng(4)\`; \`results/holdout/seed-<S>/\`), ordinary
kriging and the learned belief (grid / motes):

| held-out set (mote ids) | floor | Rand, ordinary | LS-2, ordinary | Rand, learned | LS-2, learned | Design, learned |
| --- | --- | --- | --- | --- | --- | --- |
| StdRng(1): $(python_ids) (above) | $(f3 "$(M blocked-ordinary "$FLOOR" mote_rmse_mean)") | $(f3 "$(M blocked-ordinary Rand rmse_mean)") / $(f3 "$(M blocked-ordinary Rand mote_rmse_mean)") | $(f3 "$(M blocked-ordinary LS-2 rmse_mean)") / $(f3 "$(M blocked-ordinary LS-2 mote_rmse_mean)") | $(f3 "$(M blocked-learned Rand rmse_mean)") / $(f3 "$(M blocked-learned Rand mote_rmse_mean)") | $(f3 "$(M blocked-learned LS-2 rmse_mean)") / $(f3 "$(M blocked-learned LS-2 mote_rmse_mean)") | $(f3 "$(M blocked-learned Design rmse_mean)") / $(f3 "$(M blocked-learned Design mote_rmse_mean)") |
$(for seed in "${OTHER_SEEDS[@]}"; do
  d="seed-$seed"
  ids=$(python3 -c "import json; print(', '.join(map(str, json.load(open('$BASE/$d/dataset/meta.json'))['holdout']['ids'])))")
  echo "| StdRng($seed): $ids | $(f3 "$(M "$d/blocked-ordinary" "$FLOOR" mote_rmse_mean)") | $(f3 "$(M "$d/blocked-ordinary" Rand rmse_mean)") / $(f3 "$(M "$d/blocked-ordinary" Rand mote_rmse_mean)") | $(f3 "$(M "$d/blocked-ordinary" LS-2 rmse_mean)") / $(f3 "$(M "$d/blocked-ordinary" LS-2 mote_rmse_mean)") | $(f3 "$(M "$d/blocked-learned" Rand rmse_mean)") / $(f3 "$(M "$d/blocked-learned" Rand mote_rmse_mean)") | $(f3 "$(M "$d/blocked-learned" LS-2 rmse_mean)") / $(f3 "$(M "$d/blocked-learned" LS-2 mote_rmse_mean)") | $(f3 "$(M "$d/blocked-learned" Design rmse_mean)") / $(f3 "$(M "$d/blocked-learned" Design mote_rmse_mean)") |"
done)

The paper's methods on these configs (grid / motes @ distance):

| method | random | blocked |
| --- | --- | --- |
$(for m in Rand GS LS-2 LS-3 GS-TSP RL-32 RL-21 RL-321 CF-21; do
  echo "| $m | $(cell claims-random "$m") | $(cell claims-blocked "$m") |"
done)
| $FLOOR | 0 / $(f3 "$(M claims-random "$FLOOR" mote_rmse_mean)") | 0 / $(f3 "$(M claims-blocked "$FLOOR" mote_rmse_mean)") |

MD
} >> docs/results.md
echo "docs/results.md: # Real readings rewritten from $BASE"
