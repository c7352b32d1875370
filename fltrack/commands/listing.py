"""``fltrack list``: what there is to run and what is built, one line each.

Scenarios (scenarios/*.toml, with their description), sweep files (scenarios/sweeps/*.toml)
and the FMUs ``fltrack build`` writes (every block's FMI 2 and FMI 3 FMU, the compiled ones,
the C plant), each marked built or missing."""
import tomllib
from pathlib import Path

from ..blocks import BLOCKS, FMU_DIR, SCENARIO_DIR


def _description(path: Path) -> str:
    try:
        text = tomllib.loads(path.read_text()).get("description", "")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        return f"(unreadable: {type(exc).__name__})"
    return " ".join(str(text).split())


def _short(text: str, width: int = 96) -> str:
    return text if len(text) <= width else text[: width - 3] + "..."


def fmu_files(fmu_dir: Path = FMU_DIR):
    """[(path, what)] of every FMU `fltrack build` writes into fmu_dir."""
    out = []
    for b in BLOCKS:
        out.append((fmu_dir / b.fmu_file, f"{b.name}: FMI 2.0 CS (Python, pythonfmu)"))
        out.append((fmu_dir / "fmi3" / b.fmu_file, f"{b.name}: FMI 3.0 ME + CS (Python)"))
    for b in BLOCKS:
        if b.compiled:
            out.append((fmu_dir / "compiled" / b.fmu_file, f"{b.name}: compiled FMI 2.0 ME + CS"))
            out.append((fmu_dir / "compiled" / "fmi3" / b.fmu_file,
                        f"{b.name}: compiled FMI 3.0 ME + CS"))
    out.append((fmu_dir / "c_plant.fmu", "c_plant: the hand-written C quadrotor plant (FMI 2.0)"))
    return out


def cmd_list(args):
    what = args.what
    lines = []
    if what in ("all", "scenarios"):
        found = sorted(SCENARIO_DIR.glob("*.toml"))
        lines.append(f"scenarios ({len(found)}, in {SCENARIO_DIR}; fltrack run NAME):")
        lines += [f"  {p.stem:34s} {_short(_description(p))}" for p in found]
    if what in ("all", "sweeps"):
        found = sorted((SCENARIO_DIR / "sweeps").glob("*.toml"))
        lines.append(f"sweeps ({len(found)}, in {SCENARIO_DIR / 'sweeps'}; "
                     "fltrack sweep scenarios/sweeps/NAME.toml --out DIR):")
        lines += [f"  {p.stem:34s} {_short(_description(p))}" for p in found]
    if what in ("all", "fmus"):
        files = fmu_files()
        built = sum(p.is_file() for p, _ in files)
        lines.append(f"FMUs ({built} of {len(files)} built, in {FMU_DIR}"
                     + ("; fltrack build writes the missing ones" if built < len(files) else "")
                     + "):")
        lines += [f"  {'built  ' if p.is_file() else 'missing'} {p.relative_to(FMU_DIR)!s:32s} {w}"
                  for p, w in files]
    print("\n".join(lines))
    return 0
