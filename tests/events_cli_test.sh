#!/usr/bin/env bash
# neuropose events info/convert on the real EVT 3.0 recording: evt3 -> evt2 -> csv and
# evt3 -> csv give the same events; csv -> evt3 -> csv gives them back; evt3 -> aedat4 -> csv
# too, and info reads the AEDAT 4 file; a truncated copy fails.
# events stack draws the first 5 x 1 ms stack: a PNG of 5 frames and 4 separators, with ON
# (green) and OFF (magenta) pixels.
# Usage: events_cli_test.sh NEUROPOSE SHARED_DATA_DIR. Skips (77) without the recording.
set -euo pipefail
cli=$1
input=$2/events/evt3_sample.raw
if [[ ! -f $input ]]; then
  echo "SKIP: $input is absent"
  exit 77
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

"$cli" events info "$input" >"$work/info.txt"
grep -qx 'format: Prophesee RAW EVT 3.0 (evt3)' "$work/info.txt"
grep -qx 'resolution: 1280x720' "$work/info.txt"
grep -qx 'events: 219596' "$work/info.txt"
grep -qx 'on_events: 115532' "$work/info.txt"
grep -qx 'first_t_us: 11718656' "$work/info.txt"
grep -qx 'skipped: 0' "$work/info.txt"

"$cli" events convert "$input" --to evt2 --out "$work/a.raw" >/dev/null
"$cli" events convert "$work/a.raw" --to csv --out "$work/a.csv" >/dev/null
"$cli" events convert "$input" --to csv --out "$work/direct.csv" >/dev/null
cmp "$work/a.csv" "$work/direct.csv"
[[ $(head -1 "$work/direct.csv") == "t,x,y,p" ]]
[[ $(wc -l <"$work/direct.csv") -eq 219597 ]]
"$cli" events convert "$work/direct.csv" --to evt3 --out "$work/b.raw" >/dev/null
"$cli" events convert "$work/b.raw" --to csv --out "$work/b.csv" >/dev/null
cmp "$work/b.csv" "$work/direct.csv"
"$cli" events info "$work/a.raw" | grep -x 'events: 219596' >/dev/null

# AEDAT 4: evt3 -> aedat4 -> csv gives the same CSV; info reads it.
"$cli" events convert "$input" --to aedat4 --out "$work/c.aedat4" >"$work/convert.txt"
grep -q 'iniVation AEDAT 4' "$work/convert.txt"
[[ $(head -c 14 "$work/c.aedat4") == $'#!AER-DAT4.0\r' ]]
"$cli" events info "$work/c.aedat4" >"$work/aedat4_info.txt"
grep -qx 'format: iniVation AEDAT 4 (aedat4)' "$work/aedat4_info.txt"
grep -qx 'resolution: 1280x720' "$work/aedat4_info.txt"
grep -qx 'events: 219596' "$work/aedat4_info.txt"
grep -qx 'on_events: 115532' "$work/aedat4_info.txt"
grep -qx 'first_t_us: 11718656' "$work/aedat4_info.txt"
grep -qx 'skipped: 0' "$work/aedat4_info.txt"
"$cli" events convert "$work/c.aedat4" --to csv --out "$work/c.csv" >/dev/null
cmp "$work/c.csv" "$work/direct.csv"
# --compression: zstd is smaller than the default LZ4 and none larger; all read back the same.
for compression in none zstd; do
  "$cli" events convert "$input" --to aedat4 --compression "$compression" \
    --out "$work/$compression.aedat4" >/dev/null
  "$cli" events convert "$work/$compression.aedat4" --to csv --out "$work/$compression.csv" >/dev/null
  cmp "$work/$compression.csv" "$work/direct.csv"
done
[[ $(stat -c %s "$work/zstd.aedat4") -lt $(stat -c %s "$work/c.aedat4") ]]
[[ $(stat -c %s "$work/c.aedat4") -lt $(stat -c %s "$work/none.aedat4") ]]
# CSV has no sensor size, which AEDAT 4 needs: a one-line error, exit 1, no output file.
set +e
"$cli" events convert "$work/direct.csv" --to aedat4 --out "$work/d.aedat4" 2>"$work/err.txt"
rc=$?
set -e
[[ $rc -eq 1 && ! -e $work/d.aedat4 ]]
grep -q 'sensor size' "$work/err.txt"
# A truncated AEDAT 4 file: DATA_LOSS, exit 1.
head -c 5000 "$work/c.aedat4" >"$work/cut.aedat4"
set +e
"$cli" events info "$work/cut.aedat4" 2>"$work/err.txt"
rc=$?
set -e
[[ $rc -eq 1 ]]
grep -q 'truncated AEDAT 4 packet' "$work/err.txt"

# A truncated recording: a clear error and exit code 1.
head -c 1001 "$input" >"$work/cut.raw"
set +e
"$cli" events info "$work/cut.raw" 2>"$work/err.txt"
rc=$?
set -e
[[ $rc -eq 1 ]]
grep -q 'truncated' "$work/err.txt"

# events stack: 5 frames of 1280 x 720 side by side, 2-pixel separators: 6408 x 720.
"$cli" events stack "$input" --window-ms 5 --frames 5 --out "$work/stack.png" >"$work/stack.txt"
grep -q 'stack 0 t_us 11718000..11723000 (5 frames of 1 ms' "$work/stack.txt"
[[ -s $work/stack.png ]]
file "$work/stack.png" | grep 'PNG image data, 6408 x 720, 8-bit/color RGB' >/dev/null
if command -v python3 >/dev/null; then
  # Decode the PNG (zlib + the five row filters) and count ON-green and OFF-magenta pixels.
  python3 - "$work/stack.png" <<'PY'
import struct, sys, zlib
data = open(sys.argv[1], "rb").read()
assert data[:8] == b"\x89PNG\r\n\x1a\n"
at, idat = 8, b""
while at < len(data):
    n, kind = struct.unpack(">I4s", data[at:at + 8])
    body = data[at + 8:at + 8 + n]
    if kind == b"IHDR":
        w, h, depth, colour = struct.unpack(">IIBB", body[:10])
    elif kind == b"IDAT":
        idat += body
    at += 12 + n
assert (w, h, depth, colour) == (6408, 720, 8, 2), (w, h, depth, colour)
raw, stride, prev = zlib.decompress(idat), 3 * w, bytearray(3 * w)
green = magenta = lit = 0
for y in range(h):
    f, row = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
    for i in range(stride):
        a = row[i - 3] if i >= 3 else 0
        b, c = prev[i], prev[i - 3] if i >= 3 else 0
        if f == 1: row[i] = (row[i] + a) & 255
        elif f == 2: row[i] = (row[i] + b) & 255
        elif f == 3: row[i] = (row[i] + (a + b) // 2) & 255
        elif f == 4:
            p = a + b - c
            pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            row[i] = (row[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
    for x in range(0, stride, 3):
        r, g, bl = row[x], row[x + 1], row[x + 2]
        lit += (r | g | bl) != 0
        green += g > 0 and r == 0 and bl == 0
        magenta += r > 0 and r == bl and g == 0
    prev = row
print(f"stack.png: {lit} lit pixels, {green} ON-only, {magenta} OFF-only")
assert green > 1000 and magenta > 1000, "the stack image shows no events"
PY
fi
# A stack past the end of the recording: a one-line error, exit 1.
set +e
"$cli" events stack "$input" --window-ms 5 --frames 5 --start-ms 5 --out "$work/late.png" \
  2>"$work/err.txt"
rc=$?
set -e
[[ $rc -eq 1 && ! -e $work/late.png ]]
grep -q 'no complete stack' "$work/err.txt"
echo "events CLI round trips OK"
