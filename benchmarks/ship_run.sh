#!/usr/bin/env bash
# Moves a stopped long run (benchmarks/gpu_long_run.sh) from one device machine to a later one, so
# that a run longer than a session's device time can go on in the next session. A call brings back
# at most 64 MiB and carries in at most 64 MiB (the wheels included), and a 4-seed HIQL state is
# about 145 MB, so the run travels as numbered 14 MiB parts with a sha256 manifest:
#   pack RUN_DIR       (device) the run directory (its files and its latest checkpoint) and the
#                      dataset files it trains on -> /tmp/ship/<name>.tgz, split into parts
#   out K              (device) parts 4K .. 4K+3, and the manifest, into $OUT/ship (4 x 14 MiB fit)
#   in NAME            (device) the carried parts under runs/ship/NAME: check every sha256, unpack
#                      into runs/ (the run) and runs/datasets (its data); a missing or corrupt part
#                      is named and nothing is unpacked
# Here, between the calls, the parts are copied from each call's files into runs/ship/NAME/ and
# carried back in (with `carry`, 4 parts a call; the first call also carries .whl). NAME is the run
# directory's base name. gpu_long_run.sh then resumes the run from its checkpoint.
set -uo pipefail
part_bytes=$(( 14 * 1024 * 1024 ))
parts_per_call=4
cmd=${1:?usage: ship_run.sh pack RUN_DIR | out K | in NAME}
case $cmd in
  pack)
    run=${2:?pack needs the run directory}
    [[ -f $run/config.json ]] || { echo "ship_run: $run is not a hgr_mjx.train run directory"; exit 1; }
    name=$(basename "$run")
    step=$(ls "$run/checkpoints" 2>/dev/null | grep -E '^[0-9]+$' | sort -n | tail -1)  # orbax: one folder a step
    [[ -n $step ]] || { echo "ship_run: $run has no checkpoint to ship"; exit 1; }
    latest=$run/checkpoints/$step
    ds=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['dataset']['name'])" "$run/config.json") || exit 1
    data=$(ls runs/datasets/"$ds".npz runs/datasets/"$ds"-val.npz runs/datasets/"$ds".json 2>/dev/null)
    [[ -n $data ]] || { echo "ship_run: no dataset files for $ds under runs/datasets"; exit 1; }
    rm -rf /tmp/ship && mkdir -p /tmp/ship
    tar -cf - $(find "$run" -maxdepth 1 -type f) "$latest" $data | gzip -1 > "/tmp/ship/$name.tgz" || exit 1
    (cd /tmp/ship && split -b $part_bytes -d -a 2 "$name.tgz" "$name.part" && rm "$name.tgz" \
      && sha256sum "$name".part* > "$name.sha256")
    n=$(ls /tmp/ship/"$name".part* | wc -l)
    echo "packed $run (checkpoint $(basename "$latest")) and $(echo $data | wc -w) dataset files:" \
      "$n parts, brought back by 'out 0' to 'out $(( (n - 1) / parts_per_call ))'"
    ;;
  out)
    k=${2:?out needs the call number K}
    manifest=$(ls /tmp/ship/*.sha256 2>/dev/null) || { echo "ship_run: nothing packed on this machine"; exit 1; }
    mkdir -p "$OUT/ship" && cp "$manifest" "$OUT/ship/"
    mapfile -t all < <(awk '{print $2}' "$manifest")
    for (( i = k * parts_per_call; i < (k + 1) * parts_per_call && i < ${#all[@]}; i++ )); do
      cp "/tmp/ship/${all[$i]}" "$OUT/ship/"
    done
    echo "out $k: $(ls "$OUT/ship" | tr '\n' ' ')(${#all[@]} parts in all)"
    ;;
  in)
    name=${2:?in needs the run name}
    dir=runs/ship/$name
    [[ -f $dir/$name.sha256 ]] || { echo "ship_run: $dir/$name.sha256 (the manifest) was not carried"; exit 1; }
    mapfile -t parts < <(awk -v d="$dir/" '{print d $2}' "$dir/$name.sha256")  # the manifest's parts, in order
    missing=$(for p in "${parts[@]}"; do [[ -f $p ]] || basename "$p"; done)
    [[ -z $missing ]] || { echo "ship_run: parts not carried yet: $missing"; exit 2; }
    (cd "$dir" && sha256sum --quiet -c "$name.sha256") || { echo "ship_run: a part of $name is corrupt"; exit 1; }
    cat "${parts[@]}" | gunzip | tar -xf - || exit 1  # a stray part from an older pack is left out
    echo "unpacked $name: $(ls runs/long/$name 2>/dev/null | tr '\n' ' ')"
    ;;
  *) echo "ship_run: unknown command $cmd (pack, out, in)"; exit 1 ;;
esac
