"""`ess evaluate`: the command line of ess.evaluation.evaluate (parse, one call, print)."""

from __future__ import annotations

from pathlib import Path

from ess.errors import InputError


def _counts(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"expected scan counts like 25,30,35,40, got '{text}'",
                         field="--after") from None
    if not values or min(values) < 1:
        raise InputError(f"expected positive scan counts, got '{text}'", field="--after")
    return values


def add_parsers(sub) -> None:
    ev = sub.add_parser("evaluate", help="score a mission or a registered cloud (§3.6)")
    ev.add_argument("mission", type=Path, nargs="?", help="mission folder (of ess simulate)")
    ev.add_argument("--truth", type=Path, help="built world folder: the hall as it really is")
    ev.add_argument("--twin", type=Path,
                    help="built world folder the objects are checked against (default: the "
                         "truth; with --cloud: required)")
    ev.add_argument("--cloud", type=Path, metavar="SCANS",
                    help="a registered cloud (.e57 .ply .las .laz .pcd) instead of a mission")
    ev.add_argument("--after", type=str, metavar="K,...",
                    help="also score after the first K scans, e.g. 25,30,35,40")
    ev.add_argument("-o", "--output", type=Path,
                    help="output folder (default: MISSION/evaluation)")
    ev.add_argument("--config", type=Path, help="YAML with an evaluation section")
    ev.add_argument("--threads", type=int, default=0, help="0: all cores")


def _cmd_evaluate(args) -> None:
    from ess.config import load_config
    from ess.evaluation.evaluate import evaluate_cloud, evaluate_mission
    from ess.evaluation.report import summary_table

    config = load_config(args.config)
    if args.cloud is not None:
        if args.mission is not None or args.truth is not None:
            raise InputError("--cloud scores a cloud against --twin alone; give no mission "
                             "folder or --truth with it", field="--cloud")
        if args.twin is None or args.output is None:
            raise InputError("--cloud needs --twin WORLD and -o DIR", field="--cloud")
        result = evaluate_cloud(args.cloud, args.twin, args.output, config, args.threads)
        out = args.output
    else:
        if args.mission is None or args.truth is None:
            raise InputError("give a mission folder and --truth WORLD (or --cloud with --twin)",
                             field="mission")
        after = _counts(args.after) if args.after else None
        out = args.output or args.mission / "evaluation"
        result = evaluate_mission(args.mission, args.truth, args.twin, after, out, config,
                                  args.threads)
    print(summary_table(result))
    print(f"evaluation: {out}/evaluation.json, objects.csv, density.png, pose_errors.png, ...")


COMMANDS = {("evaluate", None): _cmd_evaluate}
