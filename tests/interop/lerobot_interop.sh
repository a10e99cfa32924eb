#!/usr/bin/env bash
# The LeRobot export against real LeRobot, outside the default CI run (LeRobot pulls a multi-GB torch;
# pytest never collects tests/interop: tests/conftest.py collect_ignore).
#
#   tests/interop/lerobot_interop.sh            # from the repository root
#
# 1. a separate venv with lerobot==$LEROBOT_VERSION (kept, and reused by the next run);
#    torch from the CPU index when it answers, otherwise the torch LeRobot's pin gets from PyPI;
# 2. small synthetic shards (tests/interop/make_shards.py: the export tests' factories), exported
#    three ways: default (jpeg, no franka_q), --include-franka-q, and --include-franka-q --images video;
# 3. for each: LeRobotDataset loads it, frames and a DataLoader batch iterate, no policy input holds
#    NaN; lerobot-edit-dataset delete_episodes, split and merge run on it; LeRobot's aggregate_stats
#    pools the per-episode stats of every result (tests/interop/lerobot_checks.py);
# 4. lerobot-train (ACT, $TRAIN_STEPS steps on the CPU) on the --include-franka-q export.
#
# Environment: LEROBOT_VERSION (0.4.4, the newest for Python 3.11; 0.7.1 needs
# LEROBOT_PYTHON=python3.12), LEROBOT_PYTHON (python3.11), LEROBOT_SPEC (what pip installs),
# LEROBOT_VENV, PROJECT_PYTHON (.venv/bin/python), INTEROP_WORK (a new temporary folder),
# TORCH_INDEX (https://download.pytorch.org/whl/cpu), TRAIN_STEPS (5; 0 skips the training),
# VARIANTS (the exports to check: "default franka_q video_franka_q").
set -euo pipefail

LEROBOT_VERSION=${LEROBOT_VERSION:-0.4.4}
# 0.5 onwards keep datasets and training in extras; 0.4 has none (pip warns and goes on)
LEROBOT_SPEC=${LEROBOT_SPEC:-lerobot[dataset,training]==$LEROBOT_VERSION}
LEROBOT_PYTHON=${LEROBOT_PYTHON:-python3.11}
LEROBOT_VENV=${LEROBOT_VENV:-${TMPDIR:-/tmp}/motiontrans-lerobot-$LEROBOT_VERSION}
PROJECT_PYTHON=${PROJECT_PYTHON:-.venv/bin/python}
TORCH_INDEX=${TORCH_INDEX:-https://download.pytorch.org/whl/cpu}
TRAIN_STEPS=${TRAIN_STEPS:-5}
read -r -a VARIANTS <<< "${VARIANTS:-default franka_q video_franka_q}"
WORK=${INTEROP_WORK:-$(mktemp -d "${TMPDIR:-/tmp}/lerobot-interop.XXXXXX")}
HERE=$(cd "$(dirname "$0")" && pwd)
REPO=$(cd "$HERE/../.." && pwd)

export HF_LEROBOT_HOME="$WORK/home" HF_HUB_OFFLINE=1 HF_DATASETS_OFFLINE=1 WANDB_MODE=disabled
export PYTHONPATH="$REPO${PYTHONPATH:+:$PYTHONPATH}"
step() { printf '\n== %s\n' "$*"; }

# --- 1. the venv (pip is a quick no-op on a venv that already holds it) ----------------------------
LR_PY="$LEROBOT_VENV/bin/python"
step "$LEROBOT_VENV: $LEROBOT_SPEC"
[ -x "$LR_PY" ] || "$LEROBOT_PYTHON" -m venv "$LEROBOT_VENV"
index=()
if "$LR_PY" -c "import sys, urllib.request; urllib.request.urlopen(sys.argv[1] + '/torch/', timeout=10)" \
    "$TORCH_INDEX" 2>/dev/null; then
    index=(--extra-index-url "$TORCH_INDEX")
else
    echo "$TORCH_INDEX does not answer: torch as LeRobot's pin resolves it on PyPI (a CUDA build; runs on the CPU)"
fi
"$LR_PY" -m pip install --progress-bar off "${index[@]}" "$LEROBOT_SPEC"
"$LR_PY" -c 'import importlib.metadata as m; print("lerobot", m.version("lerobot"), "torch", m.version("torch"))'

# --- 2. shards and exports -------------------------------------------------------------------------
step "shards and exports under $WORK"
"$PROJECT_PYTHON" "$HERE/make_shards.py" "$WORK/shards"
declare -A FLAGS=(
    [default]="--images jpeg --no-franka-q"
    [franka_q]="--images jpeg --include-franka-q"
    [video_franka_q]="--images video --include-franka-q"
)
for variant in "${VARIANTS[@]}"; do
    # shellcheck disable=SC2086  # the flags are words
    "$PROJECT_PYTHON" -m commands.cli export-lerobot --dataset "$WORK/shards" \
        --out "$HF_LEROBOT_HOME/motiontrans/$variant" ${FLAGS[$variant]}
done

# episodes and frames of the export without the given episodes: "EPISODES FRAMES"
sizes() {
    "$PROJECT_PYTHON" - "$HF_LEROBOT_HOME/motiontrans/$1/meta/episodes/chunk-000/file-000.parquet" "${@:2}" <<'EOF'
import sys
import pyarrow.parquet as pq
lengths = pq.read_table(sys.argv[1]).column("length").to_pylist()
keep = [n for e, n in enumerate(lengths) if str(e) not in sys.argv[2:]]
print(len(keep), sum(keep))
EOF
}

# --- 3. load, edit, merge, aggregate ---------------------------------------------------------------
checks() { "$LR_PY" "$HERE/lerobot_checks.py" "$@"; }
edit() { "$LEROBOT_VENV/bin/lerobot-edit-dataset" "$@"; }
for variant in "${VARIANTS[@]}"; do
    repo="motiontrans/$variant"
    step "$repo"
    checks load "$repo"
    # shellcheck disable=SC2046  # sizes prints two words
    checks stats "$repo" $(sizes "$variant")
    edit --repo_id "$repo" --new_repo_id "${repo}_deleted" \
        --operation.type delete_episodes --operation.episode_indices "[0, 3]"
    # shellcheck disable=SC2046
    checks stats "${repo}_deleted" $(sizes "$variant" 0 3)
    checks load "${repo}_deleted"
    edit --repo_id "$repo" --operation.type split --operation.splits '{"train": [0, 1, 2], "val": [3, 4]}'
    # shellcheck disable=SC2046
    checks stats "${repo}_train" $(sizes "$variant" 3 4)
    # shellcheck disable=SC2046
    checks stats "${repo}_val" $(sizes "$variant" 0 1 2)
    # the merged dataset: --repo_id up to 0.4, --new_repo_id from 0.5 (each ignores the other)
    edit --repo_id "${repo}_merged" --new_repo_id "${repo}_merged" --operation.type merge \
        --operation.repo_ids "['${repo}_train', '${repo}_val']"
    # shellcheck disable=SC2046
    checks stats "${repo}_merged" $(sizes "$variant")
    checks load "${repo}_merged"
done

# --- 4. a few training steps -----------------------------------------------------------------------
if [ "$TRAIN_STEPS" -gt 0 ] && [[ " ${VARIANTS[*]} " == *" franka_q "* ]]; then
    step "lerobot-train act, $TRAIN_STEPS steps on motiontrans/franka_q"
    # no pretrained backbone: torchvision would download it; chunks of 10 fit the short episodes;
    # no --wandb flag: off by default in 0.4, gone in 0.7 (WANDB_MODE=disabled above)
    "$LEROBOT_VENV/bin/lerobot-train" --dataset.repo_id=motiontrans/franka_q \
        --dataset.root="$HF_LEROBOT_HOME/motiontrans/franka_q" --policy.type=act \
        --policy.device=cpu --policy.push_to_hub=false --policy.pretrained_backbone_weights=null \
        --policy.chunk_size=10 --policy.n_action_steps=10 --steps="$TRAIN_STEPS" --batch_size=4 \
        --num_workers=0 --log_freq=1 --save_checkpoint=false \
        --output_dir="$WORK/train"
fi

step "passed: lerobot $LEROBOT_VERSION ($WORK)"
