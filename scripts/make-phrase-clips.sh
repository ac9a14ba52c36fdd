#!/usr/bin/env bash
# Speaks every phrase of the simulated teacher's phrase bank (crates/tamer-teacher/phrases.json)
# into assets/audio/phrases/, and writes each clip's file name and length back into the bank, so
# that a simulated speaker's phrase lasts as long as its recording and `tamer-lab simulate
# --speech recorded` can play it through the voice detector, Whisper and the sentiment model.
#
# Each clip is 16 kHz mono 16-bit PCM: the phrase spoken by espeak-ng (en-gb, 150 words per
# minute), stripped of the synthesiser's leading and trailing silence, then padded with PAD
# seconds of silence before and after, so the speech runs from PAD to PAD + `seconds`.
#
# Needs: bash, espeak-ng, sox, python3 (apt-get install -y espeak-ng sox python3).
# Usage: scripts/make-phrase-clips.sh
set -euo pipefail
cd "$(dirname "$0")/.."
BANK=crates/tamer-teacher/phrases.json
OUT=assets/audio/phrases
RATE=16000
PAD=0.25
for tool in espeak-ng sox soxi python3; do
  command -v "$tool" >/dev/null || {
    echo "error: '$tool' not found; install it with: apt-get install -y espeak-ng sox python3" >&2
    exit 1
  }
done
mkdir -p "$OUT"
rm -f "$OUT"/*.wav
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
python3 -c 'import json,sys; [print(p["text"]) for p in json.load(open(sys.argv[1]))["phrases"]]' "$BANK" \
  > "$TMP/texts"
: > "$TMP/lengths"
i=0
while IFS= read -r text; do
  i=$((i + 1))
  file=$(printf '%02d_%s.wav' "$i" "$(printf '%s' "$text" | tr -c 'a-zA-Z0-9' '_' | tr -s '_' | sed 's/_$//' | tr 'A-Z' 'a-z')")
  espeak-ng -v en-gb -s 150 -w "$TMP/raw.wav" "$text"
  sox -R "$TMP/raw.wav" -r "$RATE" -c 1 -b 16 "$TMP/trim.wav" \
    silence 1 0.01 -50d reverse silence 1 0.01 -50d reverse norm -6
  sox -R "$TMP/trim.wav" -b 16 "$OUT/$file" pad "$PAD" "$PAD"
  printf '%s\t%s\n' "$file" "$(soxi -D "$TMP/trim.wav")" >> "$TMP/lengths"
done < "$TMP/texts"
python3 - "$BANK" "$TMP/lengths" "$PAD" <<'PY'
import json, sys
bank_path, lengths_path, pad = sys.argv[1], sys.argv[2], float(sys.argv[3])
bank = json.load(open(bank_path))
rows = [line.rstrip("\n").split("\t") for line in open(lengths_path)]
for phrase, (file, seconds) in zip(bank["phrases"], rows):
    phrase["clip"] = file
    phrase["seconds"] = round(float(seconds), 4)
bank["clips"] = {
    "dir": "assets/audio/phrases",
    "made_by": "scripts/make-phrase-clips.sh",
    "speech_starts_at": pad,
}
with open(bank_path, "w") as f:
    f.write("{\n")
    f.write(f'  "about": {json.dumps(bank["about"])},\n')
    f.write(f'  "clips": {json.dumps(bank["clips"])},\n')
    f.write('  "phrases": [\n')
    lines = [f"    {json.dumps(p)}" for p in bank["phrases"]]
    f.write(",\n".join(lines) + "\n  ]\n}\n")
PY
echo "wrote $i clips ($(du -ch "$OUT"/*.wav | tail -1 | cut -f1)) to $OUT and their lengths to $BANK"
