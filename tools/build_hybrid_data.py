"""Convert the public battery and PM-machine data in ../shared/data into isasim's hybrid tables.

Run from the repository root:  python tools/build_hybrid_data.py [SHARED_DATA_DIR]

Writes, in src/isasim/data/tables/:
* battery_advisor_pb12_module.csv  (ADVISOR ESS_PB12, per 12 V module, vs SOC)
* isa_advisor_pm8_efficiency.csv   (ADVISOR MC_PM8 efficiency map, long format, unscaled)

Every written file starts with '#' lines naming its source; units are in the headers.
The ADVISOR notice is in src/isasim/data/tables/NOTICE.md.
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from build_component_data import OUT, ROOT, read_rows, write_table  # noqa: E402

ADVISOR_PLACEHOLDER_EFF = 0.1


def battery_rows(adv):
    rows = read_rows(adv / "ess_pb12_hawker_genesis_vs_soc.csv")
    return [(float(r["soc"]), float(r["voc_V"]), float(r["r_dis_ohm"]), float(r["r_chg_ohm"])) for r in rows]


def pm8_efficiency_rows(adv):
    """MC_PM8 map on its (speed, torque) grid with ADVISOR's 0.1 placeholders replaced.

    Placeholders sit on the zero-speed row and the zero-torque column.  A zero-torque
    point (speed > 0) takes the efficiency of the nearest non-zero torque at the same
    speed (the map is mirror-symmetric, so +/- neighbours agree; their mean is taken);
    a zero-speed point (torque != 0) takes the efficiency of the lowest non-zero speed
    at the same torque; the corner (0, 0), whose row and column are all placeholders,
    takes the nearest non-placeholder point, the diagonal neighbour(s) at the lowest
    speed and smallest |torque|.
    """
    rows = read_rows(adv / "mc_pm8_eff_map.csv")
    speeds = sorted({float(r["speed_rad_s"]) for r in rows})
    torques = sorted({float(r["torque_Nm"]) for r in rows})
    eff = {(float(r["speed_rad_s"]), float(r["torque_Nm"])): float(r["eff"]) for r in rows}
    if len(eff) != len(speeds) * len(torques):
        raise SystemExit("mc_pm8_eff_map.csv is not a full speed x torque grid")
    for (w, t), e in eff.items():
        if (w == 0.0 or t == 0.0) != (e == ADVISOR_PLACEHOLDER_EFF):
            raise SystemExit(f"unexpected placeholder pattern at speed {w}, torque {t}: {e}")
    w1 = min(w for w in speeds if w > 0.0)
    t_neg = max(t for t in torques if t < 0.0)
    t_pos = min(t for t in torques if t > 0.0)
    out = dict(eff)
    for w in speeds:
        if w > 0.0:
            a, b = eff[(w, t_neg)], eff[(w, t_pos)]
            out[(w, 0.0)] = 0.5 * (a + b)
    for t in torques:
        if t != 0.0:
            out[(0.0, t)] = eff[(w1, t)]
    out[(0.0, 0.0)] = 0.5 * (eff[(w1, t_neg)] + eff[(w1, t_pos)])
    return [(w, t, out[(w, t)]) for w in speeds for t in torques]


def main(src):
    adv = src / "advisor"
    OUT.mkdir(parents=True, exist_ok=True)

    write_table(
        "battery_advisor_pb12_module.csv",
        ["ADVISOR 2003 ESS_PB12: Hawker Genesis 12 Ah valve-regulated lead-acid (VRLA) module, tested at NREL.",
         "6 cells x 2 V = 12 V per module; values are PER MODULE. Open-circuit voltage and total (steady)",
         "internal resistance on discharge (current out) and on charge (current in) vs state of charge.",
         "Source: huckl3b3rry87/ADVISOR_555 data/energy_storage/ESS_PB12.m (blob 952bb53d84ae), variables",
         "ess_soc, ess_voc, ess_r_dis, ess_r_chg (identical at 0/22/40 degC, one row kept), via shared/data/advisor.",
         "Note (from the source): the last r_charge_ohm point (0.15 ohm at SOC = 1) is an extrapolation.",
         "Licence: ADVISOR notice, see NOTICE.md in this folder."],
        ["soc", "voc_V", "r_discharge_ohm", "r_charge_ohm"],
        battery_rows(adv),
    )

    write_table(
        "isa_advisor_pm8_efficiency.csv",
        ["ADVISOR 2003 MC_PM8: Unique Mobility permanent-magnet motor/controller (about 8 kW continuous,",
         "11 kW peak, peak torque 25.34 N*m, 5000 rpm), spec sheet 10/1/94, efficiency data for a 100 V system.",
         "Source: huckl3b3rry87/ADVISOR_555 data/motor/MC_PM8.m (blob 63de031cec06), mc_map_spd, mc_map_trq,",
         "mc_eff_map, via shared/data/advisor. Long format, unscaled (isasim scales the axes to the ISA envelope).",
         "efficiency = shaft/electrical power (motoring, torque > 0) or electrical/shaft power (generating,",
         "torque < 0). Changed here: ADVISOR's 0.1 placeholders on the zero-torque and zero-speed rows",
         "(not physical) are replaced by the nearest non-placeholder point along the same row/column:",
         "zero torque <- the +/-2.259 N*m values at the same speed (equal by symmetry, mean taken);",
         "zero speed <- the 500 rpm value at the same torque; (0, 0) <- the 500 rpm, +/-2.259 N*m value.",
         "Licence: ADVISOR notice, see NOTICE.md in this folder."],
        ["speed_rad_s", "torque_Nm", "efficiency"],
        pm8_efficiency_rows(adv),
    )


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT.parent / "shared" / "data")
