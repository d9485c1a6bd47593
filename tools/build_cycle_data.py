"""Build the packaged drive schedules in ``src/isasim/data/cycles/``.

Usage::

    python tools/build_cycle_data.py [SOURCE_DIR]

``SOURCE_DIR`` defaults to ``../shared/data/cycles`` relative to the repository
root.  It holds the extracted reference CSVs (columns ``time_s, speed_mph,
speed_m_s, speed_km_h``; see ``PROVENANCE.md`` section 1 next to it).  Each
packaged file keeps ``time_s`` and the ``speed_m_s`` column exactly as written
in the source (the strings are copied, not re-rounded), preceded by ``#``
comment lines naming the source.
"""
import csv
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_SRC = REPO.parent / "shared" / "data" / "cycles"
OUT_DIR = REPO / "src" / "isasim" / "data" / "cycles"

ADV = "huckl3b3rry87/ADVISOR_555 @ c99ec0850f04662c0aec9f9d52d8e279e9b60e17"
ADV_NOTE = ("byte-identical copy in sateesh12/impact-of-uc-on-li-ion @ "
            "d8096cbac445497706b89db6d2b8f7cdd50efdad")
FS = "NREL/fastsim @ bd9111bbba6ff3b0827d430f1c35d415d35ff037"

# name -> (source CSV, title, original file and repository, unit note)
CYCLES = {
    "udds": ("cycle_udds.csv", "EPA UDDS (FTP-72, LA-4, FUDS) urban schedule",
             f"data/drive_cycle/CYC_UDDS.mat (cyc_mph) from {ADV}; {ADV_NOTE}",
             "speed tabulated in mph in the source; converted at 1 mph = 0.44704 m/s"),
    "hwfet": ("cycle_hwfet.csv", "EPA Highway Fuel Economy Test (HWFET)",
              f"data/drive_cycle/CYC_HWFET.mat (cyc_mph) from {ADV}; {ADV_NOTE}",
              "speed tabulated in mph in the source; converted at 1 mph = 0.44704 m/s"),
    "us06": ("cycle_us06.csv", "EPA US06 supplemental FTP (aggressive driving)",
             f"data/drive_cycle/CYC_US06.mat (cyc_mph) from {ADV}; {ADV_NOTE}",
             "speed tabulated in mph in the source; converted at 1 mph = 0.44704 m/s"),
    "nycc": ("cycle_nycc.csv", "EPA New York City Cycle (NYCC)",
             f"data/drive_cycle/CYC_NYCC.mat (cyc_mph) from {ADV}; {ADV_NOTE}",
             "speed tabulated in mph in the source; converted at 1 mph = 0.44704 m/s"),
    "nedc": ("cycle_nedc.csv", "NEDC = 4 x ECE-15 + EUDC, shared zero samples not duplicated",
             f"data/drive_cycle/CYC_ECE.mat and CYC_EUDC.mat (cyc_mph) from {ADV}; {ADV_NOTE}",
             "speed tabulated in mph in the source; converted at 1 mph = 0.44704 m/s"),
    "wltc3b": ("cycle_wltc_class3b.csv", "WLTC class 3b (UNECE GTR 15)",
               f"python/fastsim/resources/cycles/wltc_3b.csv (cycSecs, cycMps) from {FS}",
               "speed given in m/s in the source"),
}


def build(src_dir: Path, out_dir: Path = OUT_DIR) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, (fname, title, origin, unit_note) in CYCLES.items():
        src = src_dir / fname
        with open(src, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        if not rows:
            raise SystemExit(f"{src}: no data rows")
        out = out_dir / f"{name}.csv"
        with open(out, "w", newline="", encoding="utf-8") as fh:
            fh.write(f"# {title}; 1 Hz drive schedule, {len(rows)} samples.\n")
            fh.write(f"# Source: {fname} (reference extract), originally {origin}.\n")
            fh.write(f"# Units: time_s in s, speed_m_s in m/s ({unit_note}; values as in the "
                     "extract, 6 significant figures). Licence: see README.md.\n")
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(["time_s", "speed_m_s"])
            for r in rows:
                w.writerow([r["time_s"], r["speed_m_s"]])
        print(f"wrote {out.relative_to(REPO) if out.is_relative_to(REPO) else out}"
              f" ({len(rows)} rows)")


if __name__ == "__main__":
    build(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_SRC)
