#!/usr/bin/env python3
"""Independent reference of talkface's TextGrid reader
(src/corpus/textgrid.rs): praatio (PyPI `praatio`, 6.2.2).

usage:
  textgrid_ref.py read FILE...
      prints one JSON object {FILE: G}, where G is {"error": MESSAGE} when
      praatio refuses the file, else
      {"xmin": S, "xmax": S, "tiers": [{"name": N, "kind": "IntervalTier" |
       "TextTier", "xmin": S, "xmax": S, "entries": [[start, end, label] |
       [time, label], ...]}, ...]}
  textgrid_ref.py variants FILE OUTDIR
      writes FILE again through praatio's own writer, in Praat's long and
      short text formats (OUTDIR/long.TextGrid, OUTDIR/short.TextGrid), and
      the long one re-encoded as UTF-16 with a BOM, little-endian
      (long_utf16le.TextGrid) and big-endian (long_utf16be.TextGrid), as
      Praat writes files with non-ASCII labels.
"""
import json
import os
import sys

from praatio import textgrid


def read(path):
    try:
        tg = textgrid.openTextgrid(path, includeEmptyIntervals=True, reportingMode="silence")
    except Exception as e:  # praatio raises many kinds
        return {"error": f"{type(e).__name__}: {e}"}
    tiers = []
    for name in tg.tierNames:
        tier = tg.getTier(name)
        kind = "IntervalTier" if tier.tierType == textgrid.INTERVAL_TIER else "TextTier"
        entries = [list(e) for e in tier.entries]
        tiers.append({"name": name, "kind": kind, "xmin": tier.minTimestamp, "xmax": tier.maxTimestamp, "entries": entries})
    return {"xmin": tg.minTimestamp, "xmax": tg.maxTimestamp, "tiers": tiers}


def variants(path, out):
    tg = textgrid.openTextgrid(path, includeEmptyIntervals=True, reportingMode="silence")
    long_path = os.path.join(out, "long.TextGrid")
    tg.save(long_path, format="long_textgrid", includeBlankSpaces=True, reportingMode="silence")
    tg.save(os.path.join(out, "short.TextGrid"), format="short_textgrid", includeBlankSpaces=True, reportingMode="silence")
    with open(long_path, encoding="utf-8") as f:
        text = f.read()
    with open(os.path.join(out, "long_utf16le.TextGrid"), "wb") as f:
        f.write(b"\xff\xfe" + text.encode("utf-16-le"))
    with open(os.path.join(out, "long_utf16be.TextGrid"), "wb") as f:
        f.write(b"\xfe\xff" + text.encode("utf-16-be"))


def main():
    if len(sys.argv) >= 3 and sys.argv[1] == "read":
        json.dump({p: read(p) for p in sys.argv[2:]}, sys.stdout)
    elif len(sys.argv) == 4 and sys.argv[1] == "variants":
        variants(sys.argv[2], sys.argv[3])
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
