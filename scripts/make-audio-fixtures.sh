#!/usr/bin/env bash
# Makes the recorded-speech fixtures in assets/audio/ and their index, assets/audio/fixtures.json.
#
# Every file is 16 kHz, mono, 16-bit PCM. Each phrase is spoken by espeak-ng, stripped of the
# synthesiser's own leading and trailing silence (so the known speech positions below are where
# speech really starts and stops), then padded with PAD seconds of silence on both sides; a few are
# mixed with seeded noise. There is also one file of digital silence, one of noise alone, and a
# multi-utterance file (phrases separated by GAP seconds) for replay tests; the onset and end of
# every phrase in it are computed here from sox's lengths and written into fixtures.json.
#
# Needs: bash, espeak-ng, sox (apt-get install -y espeak-ng sox), awk.
# Usage: scripts/make-audio-fixtures.sh [OUTPUT_DIR]   (default: assets/audio)
# sox runs with -R (repeatable random numbers) so the noise and dither are the same on every run.
set -euo pipefail

OUT="${1:-$(cd "$(dirname "$0")/.." && pwd)/assets/audio}"
RATE=16000
PAD=0.25   # seconds of silence before and after each single phrase
LEAD=0.5   # seconds of silence before the first phrase of the multi-utterance file
GAP=1.5    # seconds of silence between phrases of the multi-utterance file

for tool in espeak-ng sox soxi awk; do
  command -v "$tool" >/dev/null || {
    echo "error: '$tool' not found; install it with: apt-get install -y espeak-ng sox" >&2
    exit 1
  }
done

mkdir -p "$OUT"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
rm -f "$OUT"/*.wav "$OUT"/fixtures.json

# file stem | transcript | expected sign of the feedback (+1 praise, -1 criticism, 0 neither) |
# espeak-ng voice | words per minute | noise ("none", or "white:AMPLITUDE" / "pink:AMPLITUDE"; the
# speech is normalised to a -6 dBFS peak and fixtures.json records the resulting speech-to-noise
# ratio, RMS over the speech alone)
PHRASES=$(cat <<'EOF'
good_job|good job|1|en-gb-x-rp|140|none
perfect|perfect|1|en-gb|140|none
great_keep_going|great, keep going|1|en-gb|140|none
yes_thats_right|yes, that's right|1|en-gb-x-rp|140|none
nice_work|nice work|1|en-gb|140|white:0.02
well_done|well done|1|en-gb-x-rp|140|none
excellent|excellent|1|en-gb|140|pink:0.04
no_wrong_way|no, wrong way|-1|en-gb-x-rp|140|none
terrible|terrible|-1|en-gb-x-rp|140|none
bad_move|bad move|-1|en-us|140|white:0.04
stop_thats_wrong|stop, that's wrong|-1|en-gb|140|none
no_not_like_that|no, not like that|-1|en-gb|140|none
awful|awful|-1|en-us|140|pink:0.06
that_was_bad|that was bad|-1|en-gb-x-rp|140|none
go_left|go left|0|en-gb-x-rp|140|none
go_right|go right|0|en-gb|140|white:0.02
move_up|move up|0|en-gb|140|none
turn_around|turn around|0|en-gb|140|none
EOF
)

# The multi-utterance file: stems of phrases above, in order.
MULTI="good_job no_wrong_way perfect go_left terrible"

duration() { soxi -D "$1"; }
json_str() { printf '"%s"' "$(printf '%s' "$1" | sed 's/\\/\\\\/g; s/"/\\"/g')"; }

ENTRIES=()
declare -A TRIMMED TRANSCRIPT SIGN

speak() { # stem transcript voice wpm -> $TMP/stem.trim.wav (16 kHz mono, no leading/trailing silence)
  espeak-ng -v "$3" -s "$4" -w "$TMP/$1.raw.wav" "$2"
  sox -R "$TMP/$1.raw.wav" -r "$RATE" -c 1 -b 16 "$TMP/$1.trim.wav" \
    silence 1 0.01 -50d reverse silence 1 0.01 -50d reverse norm -6
}

rms() { sox "$1" -n stat 2>&1 | awk '/RMS +amplitude/ { print $3 }'; }

noise_file() { # kind amplitude seconds out
  sox -R -n -r "$RATE" -c 1 -b 32 -e floating-point "$4" synth "$3" "${1}noise" vol "$2"
}

while IFS='|' read -r stem transcript sign voice wpm noise; do
  [ -z "$stem" ] && continue
  speak "$stem" "$transcript" "$voice" "$wpm"
  TRIMMED[$stem]="$TMP/$stem.trim.wav"
  TRANSCRIPT[$stem]="$transcript"
  SIGN[$stem]="$sign"
  speech=$(duration "$TMP/$stem.trim.wav")
  file="$stem.wav"
  if [ "$noise" = none ]; then
    sox -R "$TMP/$stem.trim.wav" -b 16 "$OUT/$file" pad "$PAD" "$PAD"
    noise_json=null
  else
    kind="${noise%%:*}"; amp="${noise#*:}"
    file="${stem}_${kind}noise.wav"
    total=$(awk -v s="$speech" -v p="$PAD" 'BEGIN { printf "%.6f", s + 2 * p }')
    sox -R "$TMP/$stem.trim.wav" -b 32 -e floating-point "$TMP/$stem.pad.wav" pad "$PAD" "$PAD"
    noise_file "$kind" "$amp" "$total" "$TMP/$stem.noise.wav"
    sox -R -m -v 1 "$TMP/$stem.pad.wav" -v 1 "$TMP/$stem.noise.wav" -b 16 "$OUT/$file"
    snr=$(awk -v s="$(rms "$TMP/$stem.trim.wav")" -v n="$(rms "$TMP/$stem.noise.wav")" \
      'BEGIN { printf "%.1f", 20 * log(s / n) / log(10) }')
    noise_json="{\"kind\": \"$kind\", \"amplitude\": $amp, \"snr_db\": $snr}"
  fi
  onset="$PAD"
  end=$(awk -v s="$speech" -v p="$PAD" 'BEGIN { printf "%.4f", p + s }')
  ENTRIES+=("    {\"file\": $(json_str "$file"), \"kind\": \"phrase\", \"transcript\": $(json_str "$transcript"), \"expected_sign\": $sign, \"voice\": \"$voice\", \"words_per_minute\": $wpm, \"noise\": $noise_json, \"duration_s\": $(duration "$OUT/$file"), \"segments\": [{\"transcript\": $(json_str "$transcript"), \"expected_sign\": $sign, \"onset_s\": $onset, \"end_s\": $end}]}")
done <<< "$PHRASES"

# Digital silence and noise alone: the detector must find no utterance in either.
sox -R -n -r "$RATE" -c 1 -b 16 "$OUT/silence.wav" trim 0 2.0
ENTRIES+=("    {\"file\": \"silence.wav\", \"kind\": \"silence\", \"transcript\": \"\", \"expected_sign\": 0, \"voice\": null, \"words_per_minute\": null, \"noise\": null, \"duration_s\": $(duration "$OUT/silence.wav"), \"segments\": []}")
noise_file pink 0.05 3.0 "$TMP/noise_only.wav"
sox -R "$TMP/noise_only.wav" -b 16 "$OUT/noise_only.wav"
ENTRIES+=("    {\"file\": \"noise_only.wav\", \"kind\": \"noise\", \"transcript\": \"\", \"expected_sign\": 0, \"voice\": null, \"words_per_minute\": null, \"noise\": {\"kind\": \"pink\", \"amplitude\": 0.05}, \"duration_s\": $(duration "$OUT/noise_only.wav"), \"segments\": []}")

# The multi-utterance file: LEAD s of silence, then each phrase followed by GAP s of silence.
parts=()
segments=()
t="$LEAD"
sox -R -n -r "$RATE" -c 1 -b 16 "$TMP/lead.wav" trim 0 "$LEAD"
sox -R -n -r "$RATE" -c 1 -b 16 "$TMP/gap.wav" trim 0 "$GAP"
parts+=("$TMP/lead.wav")
texts=()
for stem in $MULTI; do
  speech=$(duration "${TRIMMED[$stem]}")
  end=$(awk -v t="$t" -v s="$speech" 'BEGIN { printf "%.4f", t + s }')
  segments+=("{\"transcript\": $(json_str "${TRANSCRIPT[$stem]}"), \"expected_sign\": ${SIGN[$stem]}, \"onset_s\": $t, \"end_s\": $end}")
  texts+=("${TRANSCRIPT[$stem]}")
  parts+=("${TRIMMED[$stem]}" "$TMP/gap.wav")
  t=$(awk -v e="$end" -v g="$GAP" 'BEGIN { printf "%.4f", e + g }')
done
sox -R "${parts[@]}" -b 16 "$OUT/multi_utterance.wav"
joined=$(IFS=';'; echo "${segments[*]}" | sed 's/;/, /g')
all_text=$(printf '%s. ' "${texts[@]}" | sed 's/ $//')
ENTRIES+=("    {\"file\": \"multi_utterance.wav\", \"kind\": \"multi\", \"transcript\": $(json_str "$all_text"), \"expected_sign\": null, \"voice\": \"mixed\", \"words_per_minute\": null, \"noise\": null, \"duration_s\": $(duration "$OUT/multi_utterance.wav"), \"segments\": [$joined]}")

{
  echo "{"
  echo "  \"made_by\": \"scripts/make-audio-fixtures.sh\","
  echo "  \"synthesiser\": $(json_str "$(espeak-ng --version | sed "s/ *Data at.*//")"),"
  echo "  \"sample_rate\": $RATE,"
  echo "  \"channels\": 1,"
  echo "  \"bits_per_sample\": 16,"
  echo "  \"fixtures\": ["
  last=$((${#ENTRIES[@]} - 1))
  for i in "${!ENTRIES[@]}"; do
    if [ "$i" -lt "$last" ]; then echo "${ENTRIES[$i]},"; else echo "${ENTRIES[$i]}"; fi
  done
  echo "  ]"
  echo "}"
} > "$OUT/fixtures.json"

echo "wrote $(ls "$OUT"/*.wav | wc -l) WAV files ($(du -ch "$OUT"/*.wav | tail -1 | cut -f1)) and $OUT/fixtures.json"
