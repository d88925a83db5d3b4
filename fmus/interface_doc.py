"""Write docs/interface.md, the table of every FMU's inputs, outputs and parameters, from the FMUs."""
from __future__ import annotations

import sys
from pathlib import Path

from fmpy import read_model_description

from fmus.layout import FMU_FILE_NAMES

ORDER = tuple((fmu.removesuffix(".fmu"), instance) for instance, fmu in FMU_FILE_NAMES.items())


def interface_markdown(fmu_dir: Path) -> str:
    lines = ["# FMU interface", "",
             "Generated from the FMUs' model descriptions by `python -m fmus.interface_doc BUILD/fmus` "
             "(a test keeps it in sync). SI units, SAE axes (x forward, y right, z down); the unit is the "
             "bracket at the end of each description. This table is the source of truth for the coupling "
             "(see also `ssp/*/SystemStructure.ssd`).", ""]
    for fmu, instance in ORDER:
        md = read_model_description(str(fmu_dir / f"{fmu}.fmu"))
        lines += [f"## {fmu}.fmu (instance `{instance}`)", "", md.description or "", ""]
        for causality in ("input", "output", "parameter"):
            vars_ = [v for v in md.modelVariables if v.causality == causality]
            if not vars_:
                continue
            if causality == "parameter":
                lines += [f"### {causality}s", "", "| name | type | default | description |", "|---|---|---|---|"]
                for v in vars_:
                    start = "" if v.start is None else str(v.start)
                    if v.type == "Real" and start.endswith(".0"):
                        start = start[:-2]          # as the data files write a whole number
                    lines.append(f"| `{v.name}` | {v.type} | {start} | {v.description or ''} |")
            else:
                lines += [f"### {causality}s", "", "| name | type | description |", "|---|---|---|"]
                for v in vars_:
                    lines.append(f"| `{v.name}` | {v.type} | {v.description or ''} |")
            lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    fmu_dir = Path(argv[0]) if argv else Path("build/fmus")
    out = Path(__file__).resolve().parent.parent / "docs" / "interface.md"
    out.write_text(interface_markdown(fmu_dir))
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
