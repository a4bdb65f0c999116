#!/bin/sh
# Seeds for acoustic_model_fuzz in the corpus folder $1: each small file of Debian's US English
# model behind the byte that picks it, and the first 64 KiB of the large ones.
set -e
model=/usr/share/pocketsphinx/model/en-us/en-us
mkdir -p "$1"
i=0
for f in mdef means sendump transition_matrices feat.params variances; do
  { printf "\\$(printf '%03o' $i)"; head -c 65000 "$model/$f"; } >"$1/seed_$f"
  i=$((i + 1))
done
