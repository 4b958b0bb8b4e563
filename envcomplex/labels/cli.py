"""The command line of :mod:`envcomplex.labels`: template, check, serve, export, agree, merge."""

from __future__ import annotations

import argparse
import logging
import secrets
from pathlib import Path

from envcomplex.cli import ArgumentParser, UsageError, at_least, run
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
    _add_serve(sub.add_parser("serve", help="the labelling web app"))
    _add_export(sub.add_parser("export", help="each volunteer's Table III CSV"))
    _add_agree(sub.add_parser("agree", help="agreement between volunteers"))
    _add_merge(sub.add_parser("merge", help="one label per segment"))
    return p


def _add_serve(s: argparse.ArgumentParser) -> None:
    """``serve``: the videos, LABELS_DIR, where to listen, the campaign's settings."""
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
        "--per-segment",
        type=at_least(0),
        default=3,
        metavar="K",
        help="volunteers who label each other segment (0: any number)",
    )
    s.add_argument(
        "--gold",
        type=Path,
        help="the lead's labels CSV of known levels, mixed into every volunteer's segments",
    )
    s.add_argument(
        "--gold-rate",
        type=float,
        default=0.05,
        help="share of each volunteer's segments that are gold",
    )
    s.add_argument(
        "--practice",
        type=Path,
        help="a labels CSV of practice segments with known levels, shown after the "
        "instructions with the known level after each try (answers kept apart, never merged)",
    )
    s.add_argument(
        "--min-watch-s",
        type=at_least(0.0, float),
        default=4.0,
        help="the least time a segment is shown before it can be labelled [s]",
    )
    s.add_argument(
        "--strip-workers", type=at_least(1), default=2, help="threads rendering keyframe strips"
    )
    s.add_argument(
        "--predict",
        type=Path,
        help="predict's --out folder (<video>/segments.csv): most uncertain segments first",
    )


def _add_export(e: argparse.ArgumentParser) -> None:
    """``export``: LABELS_DIR, which volunteers, the output folder."""
    e.add_argument("labels_dir", type=Path, metavar="LABELS_DIR")
    e.add_argument("--volunteer", action="append", help="only this volunteer (repeatable)")
    e.add_argument("--out", type=Path, help="folder for <volunteer>.csv (LABELS_DIR/export)")


def _add_agree(a: argparse.ArgumentParser) -> None:
    """``agree``: LABELS_DIR, the bootstrap, the gold kappa threshold."""
    a.add_argument("labels_dir", type=Path, metavar="LABELS_DIR")
    a.add_argument("--bootstrap", type=int, default=1000, help="bootstrap draws for alpha")
    a.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    a.add_argument(
        "--gold-kappa",
        type=float,
        default=0.6,
        help="flag volunteers whose quadratic kappa against the gold levels is below this",
    )


def _add_merge(m: argparse.ArgumentParser) -> None:
    """``merge``: LABELS_DIR and the merged CSV."""
    m.add_argument("labels_dir", type=Path, metavar="LABELS_DIR")
    m.add_argument("--out", type=Path, help="the merged CSV (LABELS_DIR/merged.csv)")


def _server(app, host: str, port: int):
    """Werkzeug's threaded server on loopback; waitress, a production server, elsewhere."""
    if host in LOCAL_HOSTS:
        from werkzeug.serving import make_server

        logging.getLogger("werkzeug").setLevel(logging.WARNING)  # no line per request
        server = make_server(host, port, app, threaded=True)
        return server, server.server_port, server.serve_forever, server.server_close, "werkzeug"
    try:
        from waitress import create_server
    except ImportError:
        raise ValueError(
            f"--host {host}: serving beyond loopback needs waitress (pip install -e '.[labels]')"
        ) from None
    server = create_server(app, host=host, port=port, threads=16, channel_timeout=60)
    return server, server.effective_port, server.run, server.close, "waitress"


def _campaign(args: argparse.Namespace):
    """The catalogue, the settings and the serving options the arguments describe."""
    from envcomplex.jobs import file_sha256
    from envcomplex.labels.app import ServeOptions
    from envcomplex.labels.campaign import (
        GOLD_FILE,
        PRACTICE_FILE,
        CampaignSettings,
        known_levels,
        save_campaign,
    )
    from envcomplex.labels.log import normalise_log_names
    from envcomplex.labels.segments import Catalogue, entropy_by_segment

    root = args.bdd_root or args.videos
    catalogue = Catalogue.from_root(root)
    for line in catalogue.skipped:
        print(f"skipped {line}")
    if not catalogue.segments:
        raise ValueError(f"{root}: no video with a whole segment")
    ids = set(catalogue.by_id)
    gold = known_levels(args.gold, ids) if args.gold else {}
    practice = known_levels(args.practice, ids) if args.practice else {}
    both = sorted(set(gold) & set(practice))
    if both:
        raise ValueError(f"--practice and --gold share {both[0]}: practice answers are shown")
    settings = CampaignSettings(
        str(catalogue.root),
        args.seed,
        args.shared,
        str(args.predict.resolve()) if args.predict else None,
        per_segment=args.per_segment,
        gold_sha256=file_sha256(args.gold) if args.gold else None,
        gold_rate=args.gold_rate if args.gold else 0.0,
    )
    save_campaign(args.out, settings, catalogue)
    for name, path in ((GOLD_FILE, args.gold), (PRACTICE_FILE, args.practice)):
        if path is not None:
            atomic_write_text(args.out / name, path.read_text(encoding="utf-8-sig"))
    for line in normalise_log_names(args.out / "logs") if (args.out / "logs").is_dir() else []:
        print(f"renamed log {line}")
    options = ServeOptions(
        token=None,
        lead_token=secrets.token_urlsafe(16),
        min_watch_s=args.min_watch_s,
        practice=practice,
        uncertainty=entropy_by_segment(args.predict) if args.predict else None,
        strip_workers=args.strip_workers,
    )
    return catalogue, settings, options, len(gold)


def _serve(args: argparse.Namespace) -> int:
    from envcomplex.labels.app import create_app

    if args.host not in LOCAL_HOSTS and not args.allow_remote:
        raise ValueError(f"--host {args.host} exposes the app: add --allow-remote (and a token)")
    token = args.token or (secrets.token_urlsafe(16) if args.allow_remote else None)
    if token is not None and len(token) < 12:
        raise ValueError("--token must be at least 12 characters")
    if not 0.0 <= args.gold_rate < 1.0:
        raise ValueError(f"--gold-rate must be in [0, 1), got {args.gold_rate}")
    catalogue, settings, options, n_gold = _campaign(args)
    options.token = token
    app = create_app(catalogue, args.out, settings, options)
    server, port, forever, close, kind = _server(app, args.host, args.port)
    host = f"[{args.host}]" if ":" in args.host else args.host
    base = f"http://{host}:{port}/"
    url = base + (f"?token={token}" if token else "")
    print(f"{len(catalogue.segments)} segments of {len(catalogue.videos)} videos; open {url}")
    extras = [f"{n_gold} gold at {settings.gold_rate:g}"] if n_gold else []
    extras += [f"{len(options.practice)} practice"] if options.practice else []
    k = f"{settings.per_segment} volunteers a segment" if settings.per_segment else "no cap"
    print(f"campaign: {k}, shared {settings.shared:g}" + "".join(f", {e}" for e in extras))
    lead = f"lead={options.lead_token}" + (f"&token={token}" if token else "")
    print(f"the lead's pages: {base}status?{lead} and {base}review?{lead} ({kind} server)")
    print(f"answers go to {Path(args.out) / 'logs'}; Ctrl-C stops")
    try:
        forever()
    except KeyboardInterrupt:
        pass
    finally:
        close()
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
    from envcomplex.labels.campaign import load_answers, load_gold

    answers = load_answers(args.labels_dir)
    if len(answers) < 2:
        raise ValueError(f"{args.labels_dir}: {len(answers)} volunteer(s); agreement needs two")
    levels = {name: {s: a[0] for s, a in given.items()} for name, given in answers.items()}
    gold = {s: g[0] for s, g in load_gold(args.labels_dir).items()}
    report = agreement(levels, args.bootstrap, args.seed, gold, args.gold_kappa)
    out = args.labels_dir
    atomic_write_json(out / "agreement.json", report)
    text = agreement_markdown(report)
    atomic_write_text(out / "agreement.md", "# Agreement between volunteers\n\n" + text)
    plot_pair_confusion(report["confusion"], out / "agreement_confusion.png")
    print(text)
    print(f"wrote {out / 'agreement.json'}, agreement.md, agreement_confusion.png")
    return 0


def _merge(args: argparse.Namespace) -> int:
    from envcomplex.labels.campaign import load_answers, load_gold, load_reviews, load_segments
    from envcomplex.labels.merge import write_merged

    out = args.out or args.labels_dir / "merged.csv"
    review = out.with_name(out.stem + "_review.csv")
    reviews, gold = load_reviews(args.labels_dir), load_gold(args.labels_dir)
    segments, answers = load_segments(args.labels_dir), load_answers(args.labels_dir)
    n, disputed = write_merged(segments, answers, out, review, reviews, gold)
    settled = sum(d["segment"] in reviews for d in disputed)
    print(
        f"{n} segments labelled, {len(disputed)} with levels 2 or more apart, {settled} of "
        f"them given a final level in the review view (see {review}); {len(gold)} gold"
    )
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
