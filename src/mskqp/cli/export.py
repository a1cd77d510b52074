"""``mskqp export-osim``: a case as an OpenSim model file, and optionally its motion."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import MskqpError
from ..export.osim import export_loads, export_osim
from ..report.storage import motion_storage
from ..io.storage import write_storage
from ..pipeline.cases import load_case


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export-osim", help="write a case as an OpenSim model (.osim)",
                       description="Write the model of a case as an OpenSim 4 model file: bodies, "
                                   "joints, drivers as coordinates, MTUs as rigid-tendon muscles, "
                                   "external forces. Recorded loads go to an ExternalLoads file "
                                   "beside it, OUT_loads.xml with its data OUT_loads.mot. What "
                                   "OpenSim cannot express is listed as comments in the file "
                                   "(see docs/opensim.md).")
    p.add_argument("case", help="a shipped case name (case1 … case5) or a case file (.toml)")
    p.add_argument("--out", required=True, type=Path, help="the .osim file to write")
    p.add_argument("--motion", type=Path, metavar="FILE.mot",
                   help="also write the prescribed coordinates (degrees) as an OpenSim motion")
    p.set_defaults(func=run)


# what OpenSim expects of each file, by suffix: a model, and a motion (storage file)
SUFFIXES = {"--out": (".osim",), "--motion": (".mot", ".sto")}


def run(args: argparse.Namespace) -> int:
    for option, path in (("--out", args.out), ("--motion", args.motion)):
        if path is not None and path.suffix.lower() not in SUFFIXES[option]:
            raise MskqpError(f"{path}: {option} must name a {' or '.join(SUFFIXES[option])} "
                             f"file (OpenSim tells its files by their suffix), e.g. "
                             f"{path.with_suffix(SUFFIXES[option][0])}")
    case = load_case(args.case)
    for path in (args.out, args.motion):
        if path is not None:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise MskqpError(f"{path}: cannot create its folder ({exc.strerror})") from None
    print(f"wrote {export_osim(case, args.out)}")
    loads = export_loads(case, args.out.with_name(f"{args.out.stem}_loads.xml"))
    if loads is not None:
        print("wrote " + " and ".join(map(str, loads)))
    if args.motion is not None:
        print(f"wrote {write_storage(args.motion, motion_storage(case, case.motion.times))}")
    return 0
