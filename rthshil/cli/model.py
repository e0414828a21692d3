"""``rthshil model``: write large numerical substructures as files a scenario can name."""

from __future__ import annotations

import argparse
import sys

from ..base.cliargs import count, non_negative, output_file, output_folder, positive
from ..base.jsonfile import write_json


def add_parser(sub) -> None:
    p = sub.add_parser("model", help="write a large numerical substructure (matrices + scenario TOML)")
    p.add_argument("kind", choices=("shear-building",), help="shear-building: n storeys hung from the moving base")
    p.add_argument("--dofs", type=count, required=True, help="storeys (DOF)")
    p.add_argument("--out", type=output_folder, required=True, help="folder for the matrices (.mtx, .npy) and the scenario TOML")
    p.add_argument("--name", help="scenario name (default shear-building-N)")
    p.add_argument("--storey-mass-kg", type=positive, default=9.6187)
    p.add_argument("--storey-stiffness-n-per-m", type=positive, default=10_000.0)
    p.add_argument("--storey-damping-n-s-per-m", type=non_negative, default=500.0)
    p.add_argument("--storey-height-m", type=positive, default=0.2)
    p.add_argument("--base-scenario", default="kist-table1", help="the rest of the scenario (specimen, ILC, NPC, ...)")
    p.add_argument("--opensees", action="store_true",
                   help="as an OpenSees model script (rthshil[opensees]) instead of matrix files")
    p.add_argument("--yield-force-n", type=positive,
                   help="--opensees: bilinear storey springs (Steel01) yielding at this force: a nonlinear frame")
    p.add_argument("--integrator", help="--opensees: OpenSees' integrator command (default \"Newmark 0.5 0.25\")")
    p.add_argument("--json", type=output_file, help="result file (default: stdout)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..base.config import ConfigError
    from ..model.matrix_files import write_model
    from ..model.shear_building import shear_building

    if args.yield_force_n is not None and not args.opensees:
        raise ConfigError("--yield-force-n makes a nonlinear OpenSees model: add --opensees")
    if args.integrator is not None and not args.opensees:
        raise ConfigError("--integrator is OpenSees' integrator of an --opensees model: add --opensees")
    if args.opensees:
        from ..model.opensees import write_opensees_model
        from ..model.scenario import OPENSEES_INTEGRATORS

        integrator = args.integrator or "Newmark 0.5 0.25"
        if integrator.split()[0] not in OPENSEES_INTEGRATORS if integrator.split() else True:
            raise ConfigError(f"--integrator '{integrator}': not one of OpenSees' transient integrators "
                              f"({', '.join(OPENSEES_INTEGRATORS)})")

        shear_building(args.dofs, args.storey_mass_kg, args.storey_stiffness_n_per_m,
                       args.storey_damping_n_s_per_m, args.storey_height_m)  # the same checks
        name = args.name or f"opensees-shear-building-{args.dofs}"
        path = write_opensees_model(args.dofs, args.out, name, args.base_scenario, integrator,
                                    storey_mass_kg=args.storey_mass_kg,
                                    storey_stiffness_n_per_m=args.storey_stiffness_n_per_m,
                                    storey_damping_n_s_per_m=args.storey_damping_n_s_per_m,
                                    storey_height_m=args.storey_height_m, yield_force_n=args.yield_force_n)
        print(f"rthshil model: {name} (OpenSees, {args.dofs} storeys) in {path}", file=sys.stderr)
        write_json(args.json, {"scenario": str(path), "dofs": args.dofs, "opensees": True})
        return 0
    model = shear_building(args.dofs, args.storey_mass_kg, args.storey_stiffness_n_per_m,
                           args.storey_damping_n_s_per_m, args.storey_height_m)
    name = args.name or f"shear-building-{args.dofs}"
    path = write_model(model, args.out, name, args.base_scenario)
    print(f"rthshil model: {name} ({args.dofs} DOF) in {path}; run it with --scenario {path}", file=sys.stderr)
    write_json(args.json, {"scenario": str(path), "dofs": args.dofs, "interface_dof": model.interface_dof})
    return 0
