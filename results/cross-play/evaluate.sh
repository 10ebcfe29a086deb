#!/bin/bash
# The cross-play evaluation of results/cross-play/ for one env, from the repository root:
#   bash results/cross-play/evaluate.sh C2-fixed
#   bash results/cross-play/evaluate.sh C2-fixed gen2    # the second generation (seeds 20-24): gen2/, gen2-vs-held-out/
#   bash results/cross-play/evaluate.sh C2-fixed population  # seeds 10-14 with their own training partners
#                                                    (population A of the tuned config): partners-vs-population/
#   bash results/cross-play/evaluate.sh C2-fixed symmetric  # the symmetric seeds 10-14 alone (symmetric/) and
#                                                    with the fresh population (symmetric-vs-fresh/, 200 episodes)
#   bash results/cross-play/evaluate.sh R3 symmetric-long   # the same for R3's symmetric seeds continued 1000
#                                                    stage-2 iterations (symmetric-long/, symmetric-long-vs-fresh/)
#   bash results/cross-play/evaluate.sh C2-fixed fresh   # seeds 10-14 and the plain IATRPO seeds 0-4 with the
#                                                    fresh population (fresh/runs/, never a training partner):
#                                                    vs-fresh/, 200 episodes per cell
# Four matrices of 1000 episodes per cell (evaluation seed 0), each in results/cross-play/<ENV>/:
#   partners-vs-held-out  the partner-robust seeds 10-14 with the held-out IATRPO seeds 3, 4 (population B)
#   partners              the partner-robust seeds alone (the paper's 20 mixed teams)
#   iatrpo, matrpo        the paper reproduction's seeds 0-4 of each
set -euo pipefail
env=$1
P=results/paper-reproduction/runs
X=results/cross-play/runs
out=results/cross-play/$env
run() { iamarl evaluate "$@" --cross-play --episodes 1000 --seed 0 --no-progress --threads 1; }
if [ "${2:-}" = gen2 ]; then
  gen2=("$X/$env-iatrpo+partners-gen2-s"2{0,1,2,3,4})
  run "${gen2[@]}" "$P/$env-iatrpo-s3" "$P/$env-iatrpo-s4" --out "$out/gen2-vs-held-out"
  run "${gen2[@]}" --out "$out/gen2"
  exit 0
fi
if [ "${2:-}" = symmetric ] || [ "${2:-}" = symmetric-long ]; then
  symmetric=("$X/$env-iatrpo+$2-s"1{0,1,2,3,4})
  run "${symmetric[@]}" --out "$out/$2"
  iamarl evaluate "${symmetric[@]}" --population fresh results/cross-play/fresh/runs/"$env"-{iatrpo,matrpo,independent}-s*-r2 \
      --cross-play --episodes 200 --seed 0 --no-progress --threads 1 --out "$out/$2-vs-fresh"
  exit 0
fi
robust=("$X/$env-iatrpo+partners-s"1{0,1,2,3,4})
if [ "${2:-}" = fresh ]; then
  iamarl evaluate "${robust[@]}" "$P/$env-iatrpo-s"{0,1,2,3,4} --population fresh results/cross-play/fresh/runs/"$env"-{iatrpo,matrpo,independent}-s*-r2 \
      --cross-play --episodes 200 --seed 0 --no-progress --threads 1 --out "$out/vs-fresh"
  exit 0
fi
if [ "${2:-}" = population ]; then
  mapfile -t population < <(python -c "import sys; from trainers.api import partners_config_file
from trainers.config import build_config, load_toml
print('\n'.join(build_config(load_toml(partners_config_file(sys.argv[1], 'iatrpo'))).stage2_partners))" "$env")
  run "${robust[@]}" "${population[@]}" --out "$out/partners-vs-population"
  exit 0
fi
run "${robust[@]}" "$P/$env-iatrpo-s3" "$P/$env-iatrpo-s4" --out "$out/partners-vs-held-out"
run "${robust[@]}" --out "$out/partners"
run "$P/$env-iatrpo-s"{0,1,2,3,4} --out "$out/iatrpo"
run "$P/$env-matrpo-s"{0,1,2,3,4} --out "$out/matrpo"
