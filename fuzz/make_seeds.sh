#!/bin/sh
# Regenerates fuzz/seeds/ (every seed is made by code; nothing is copied
# from licensed data). Run from anywhere; needs python3 and cargo.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
cd "$here/.."
cargo build --release --no-default-features --bin talkface
tf="$PWD/target/release/talkface"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
rm -rf "$here/seeds"
python3 "$here/make_seeds.py" "$tmp/obj"

# A small GLB from the project's exporter: the cube with one morph target.
"$tf" mesh import --obj "$tmp/obj/cube.obj" --morph jawOpen="$tmp/obj/cube_open.obj" --units cm --out "$here/seeds/gltf/cube_morph.glb"

# A tiny synthetic corpus, and a model trained on it by the project.
mkdir -p "$here/seeds/model"
"$tf" synth --out "$tmp/corpus" --speakers 1 --sentences 2 --takes 2
"$tf" train --corpus "$tmp/corpus" --out "$here/seeds/model/spk1.tfmodel" --epochs 3 --hidden 2 --components 2
"$tf" train --corpus "$tmp/corpus" --out "$here/seeds/model/spk1_rms.tfmodel" --epochs 2 --hidden 1 --components 1 --lpc-order 4 --rms --no-smooth
# Version 2: every estimator beyond the paper's, MFCC+delta features.
"$tf" train --corpus "$tmp/corpus" --out "$here/seeds/model/v2_all_estimators.tfmodel" --epochs 3 --hidden 2 --components 2 \
  --estimators neural,linear,ridge,mlp,tcn --context 1 --mlp-width 4 --mlp-layers 1 --tcn-channels 3 --tcn-blocks 1
"$tf" train --corpus "$tmp/corpus" --out "$here/seeds/model/v2_mfcc_d.tfmodel" --epochs 2 --hidden 1 --components 1 \
  --features mfcc --mfcc-coeffs 4 --mel-filters 8 --deltas --estimators neural,linear,ridge --context 1
cp "$tmp/corpus/corpus.toml" "$here/seeds/manifest/synth.toml"
first=$(ls "$tmp/corpus/tracks" | head -n 1)
head -n 6 "$tmp/corpus/tracks/$first" > "$here/seeds/tracks_csv/synth_head.csv"
ls -l "$here"/seeds/*

# A model whose hidden size overflows hidden × inputs (a fixed finding: it
# panicked with overflow checks on); kept as a seed so the fuzzer replays it.
python3 - "$here/seeds/model/spk1.tfmodel" "$here/seeds/model/huge_hidden.tfmodel" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
m["neural"]["hidden"] = 2**62
open(sys.argv[2], "w").write(json.dumps(m))
PY
