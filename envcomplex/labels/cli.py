"""The command line of :mod:`envcomplex.labels`: template, check, serve, export, agree, merge."""

from __future__ import annotations

import argparse
import logging
import secrets
from pathlib import Path

from envcomplex.cli import ArgumentParser, UsageError, run
from envcomplex.data.labels import add_commands, run_command
from envcomplex.io import atomic_write_json, atomic_write_text

LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def build_parser() -> argparse.ArgumentParser:
    """Every subcommand's arguments."""
    p = ArgumentParser(
        prog="python -m envcomplex.labels",
        description="Complexity labels of 4 s segments: write a template, check a file, "
        "label in the browser, measure agreement, merge.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    add_commands(sub)
    s = sub.add_parser("serve", help="the labelling web app")
    where = s.add_mutually_exclusive_group(required=True)
    where.add_argument("--bdd-root", type=Path, help="BDD100K root (videos/, info/)")
    where.add_argument("--videos", type=Path, help="a plain folder of .mp4/.mov videos")
    s.add_argument("--out", type=Path, required=True, help="LABELS_DIR: logs, cache, campaign")
    s.add_argument("--port", type=int, default=8765, help="TCP port (0: any free one)")
    s.add_argument("--host", default="127.0.0.1", help="interface to bind")
    s.add_argument(
        "--allow-remote",
        action="store_true",
        help="allow a --host other than 127.0.0.1 (a token is then required)",
    )
    s.add_argument("--token", help="require this token (default with --allow-remote: a new one)")
    s.add_argument("--seed", type=int, default=0, help="seed of the shared set and the orders")
    s.add_argument(
        "--shared", type=float, default=0.2, help="share of segments every volunteer labels"
    )
    s.add_argument(
        "--predict",
        type=Path,
        help="predict's --out folder (<video>/segments.csv): most uncertain segments first",
    )
    e = sub.add_parser("export", help="each volunteer's Table III CSV")
    e.add_argument("labels_dir", type=Path, metavar="LABELS_DIR")
    e.add_argument("--volunteer", action="append", help="only this volunteer (repeatable)")
    e.add_argument("--out", type=Path, help="folder for <volunteer>.csv (LABELS_DIR/export)")
    a = sub.add_parser("agree", help="agreement between volunteers")
    a.add_argument("labels_dir", type=Path, metavar="LABELS_DIR")
    a.add_argument("--bootstrap", type=int, default=1000, help="bootstrap draws for alpha")
    a.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    m = sub.add_parser("merge", help="one label per segment")
    m.add_argument("labels_dir", type=Path, metavar="LABELS_DIR")
    m.add_argument("--out", type=Path, help="the merged CSV (LABELS_DIR/merged.csv)")
    return p


def _serve(args: argparse.Namespace) -> int:
    from werkzeug.serving import make_server

    from envcomplex.labels.app import create_app
    from envcomplex.labels.campaign import CampaignSettings, save_campaign
    from envcomplex.labels.segments import Catalogue, entropy_by_segment

    if args.host not in LOCAL_HOSTS and not args.allow_remote:
        raise ValueError(f"--host {args.host} exposes the app: add --allow-remote (and a token)")
    token = args.token or (secrets.token_urlsafe(16) if args.allow_remote else None)
    if token is not None and len(token) < 12:
        raise ValueError("--token must be at least 12 characters")
    root = args.bdd_root or args.videos
    catalogue = Catalogue.from_root(root)
    for line in catalogue.skipped:
        print(f"skipped {line}")
    if not catalogue.segments:
        raise ValueError(f"{root}: no video with a whole segment")
    predict = str(args.predict.resolve()) if args.predict else None
    settings = CampaignSettings(str(catalogue.root), args.seed, args.shared, predict)
    uncertainty = entropy_by_segment(args.predict) if args.predict else None
    save_campaign(args.out, settings, catalogue)
    app = create_app(catalogue, args.out, settings, token, uncertainty)
    logging.getLogger("werkzeug").setLevel(logging.WARNING)  # no line per request
    server = make_server(args.host, args.port, app, threaded=True)
    host = f"[{args.host}]" if ":" in args.host else args.host
    url = f"http://{host}:{server.server_port}/" + (f"?token={token}" if token else "")
    print(f"{len(catalogue.segments)} segments of {len(catalogue.videos)} videos; open {url}")
    print(f"answers go to {Path(args.out) / 'logs'}; Ctrl-C stops")
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0


def _export(args: argparse.Namespace) -> int:
    from envcomplex.labels.campaign import load_answers, load_segments
    from envcomplex.labels.merge import export_volunteer

    segments, answers = load_segments(args.labels_dir), load_answers(args.labels_dir)
    names = args.volunteer or sorted(answers)
    unknown = [n for n in names if n not in answers]
    if unknown:
        raise ValueError(f"no log of volunteer(s) {unknown} in {args.labels_dir}")
    out = args.out or args.labels_dir / "export"
    for name in names:
        path = export_volunteer(segments, answers[name], out / f"{name}.csv")
        print(f"{name}: {len(answers[name])} of {len(segments)} segments labelled; wrote {path}")
    return 0


def _agree(args: argparse.Namespace) -> int:
    from envcomplex.labels.agree import agreement, agreement_markdown, plot_pair_confusion
    from envcomplex.labels.campaign import load_answers

    answers = load_answers(args.labels_dir)
    if len(answers) < 2:
        raise ValueError(f"{args.labels_dir}: {len(answers)} volunteer(s); agreement needs two")
    levels = {name: {s: a[0] for s, a in given.items()} for name, given in answers.items()}
    report = agreement(levels, args.bootstrap, args.seed)
    out = args.labels_dir
    atomic_write_json(out / "agreement.json", report)
    text = agreement_markdown(report)
    atomic_write_text(out / "agreement.md", "# Agreement between volunteers\n\n" + text)
    plot_pair_confusion(report["confusion"], out / "agreement_confusion.png")
    print(text)
    print(f"wrote {out / 'agreement.json'}, agreement.md, agreement_confusion.png")
    return 0


def _merge(args: argparse.Namespace) -> int:
    from envcomplex.labels.campaign import load_answers, load_segments
    from envcomplex.labels.merge import write_merged

    out = args.out or args.labels_dir / "merged.csv"
    review = out.with_name(out.stem + "_review.csv")
    n, disputed = write_merged(
        load_segments(args.labels_dir), load_answers(args.labels_dir), out, review
    )
    print(f"{n} segments labelled, {len(disputed)} with levels 2 or more apart (see {review})")
    print(f"wrote {out}")
    return 0


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if args.command in ("template", "check"):
        return run_command(args)
    command = {"serve": _serve, "export": _export, "agree": _agree, "merge": _merge}
    try:
        return command[args.command](args)
    except (ValueError, OSError) as e:
        raise UsageError(str(e)) from None


def main(argv: list[str] | None = None) -> int:
    """``python -m envcomplex.labels COMMAND ...``; returns the exit status (bad input: one
    ``error:`` line and 2)."""
    return run(_main, argv)


__all__ = ["build_parser", "main"]
