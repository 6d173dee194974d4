"""The results page's table (docs/results.md), written from a ``tlfd reproduce`` run's ``results.json``.

    python -m execution.reproduce.readme RESULTS_JSON [--out docs/results.md]
    python -m execution.reproduce.readme --check docs/results.md

``--readme FILE`` is another name for ``--out FILE``. The table goes between the two markers below
in the page (the rest of the file is kept), and names the ``results.json`` it came from, relative to
the page's folder; every cell is a string that ``results.json`` holds (``figure``,
``published_text``, ``ours_text``, ``difference_text``), so :func:`check_table` can verify that
every number in the table appears in that file, and :func:`stale_stages` that the code each of
its figures' stages ran is still the checkout's (``results.json`` keeps every stage's code files
and their hashes): a figure whose stage's code changed predates a change that could move it. Both
run with ``--check``; a table is written only from a ``results.json`` with no stale stage.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path
from typing import Any

from execution.reproduce.code import CodeSnapshot, snapshot
from formats.atomic import write_text_atomic
from formats.errors import UserError
from formats.jsonfile import read_json_object

BEGIN = "<!-- tlfd-reproduce-results: begin -->"
END = "<!-- tlfd-reproduce-results: end -->"
SOURCE = re.compile(r"^From `([^`]+)`")
NUMBER = re.compile(r"[-+]?\d+(?:[.,]\d+)*")
RESULTS_PAGE = Path("docs/results.md")


def read_results(path: Path) -> dict[str, Any]:
    results = read_json_object(path, UserError)
    if results.get("format") != "tlfd-reproduce-results" or "figures" not in results:
        raise UserError(f"{path}: not a tlfd reproduce results.json (no format 'tlfd-reproduce-results')")
    return results


def results_table(results: dict[str, Any], source: str) -> str:
    """The markdown table of every figure of ``results`` (published ones with their difference)."""
    m = results["machine"]
    lines = [f"From `{source}` (`{results['command']}`; counts: {results['counts']}; {m['cores']} cores, "
             f"{m['cpu']}, GPU: {m['gpu']}).", "",
             "| id | figure | published | ours | difference |", "|---|---|---|---|---|"]
    for f in results["figures"]:
        published = f.get("published_text", "not published")
        difference = f.get("difference_text", "not comparable")
        lines.append(f"| {f['id']} | {f['figure']} | {published} | {f['ours_text']} | {difference} |")
    return "\n".join(lines)


def stale_stages(results: dict[str, Any], source: Path, code: CodeSnapshot | None = None) -> list[str]:
    """One line per stage of ``results``' figures whose code files differ from the checkout's (``code``,
    default: read now), naming the files; for a ``results.json`` without per-stage code records, one
    line when its code version is not the checkout's."""
    code = code or snapshot()
    if "code_files" not in results:
        if results.get("code_version") == code.version:
            return []
        return [f"{source}: written by other code ({str(results.get('code_version'))[:12]}, this checkout "
                f"{code.version[:12]}) and without per-stage code records: every figure may be stale "
                "(run tlfd reproduce again)"]
    recorded = results["code_files"]
    problems = []
    for name in sorted({f["stage"] for f in results["figures"]}):
        files = results["stages"].get(name, {}).get("code_files", [])
        changed = [path for path in files if code.files.get(path) != recorded.get(path)]
        if changed:
            shown = ", ".join(changed[:4]) + (f" and {len(changed) - 4} more" if len(changed) > 4 else "")
            problems.append(f"stage {name}: its code changed since {source} was written ({shown}); "
                            "its figures may be stale (run tlfd reproduce again)")
    return problems


def write_results_table(results_path: Path, page: Path = RESULTS_PAGE, code: CodeSnapshot | None = None) -> Path:
    """Replace what lies between the page's markers by the table of ``results_path`` (refused when a
    stage of its figures ran other code than the checkout's)."""
    results = read_results(results_path)
    stale = stale_stages(results, results_path, code)
    if stale:
        raise UserError(stale[0] + (f" (and {len(stale) - 1} more stage(s))" if len(stale) > 1 else ""))
    text = page.read_text()
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise UserError(f"{page}: expected one {BEGIN} line before one {END} line")
    head, rest = text.split(BEGIN)
    _, tail = rest.split(END)
    source = Path(os.path.relpath(results_path.resolve(), page.resolve().parent)).as_posix()
    return write_text_atomic(page, f"{head}{BEGIN}\n{results_table(results, source)}\n{END}{tail}")


def page_results(page: Path) -> tuple[Path | None, list[str], list[str]]:
    """(the ``results.json`` the page's table names, the table's rows, problems finding them)."""
    text = page.read_text()
    if BEGIN not in text or END not in text:
        return None, [], [f"{page}: no {BEGIN} ... {END} block"]
    block = text.split(BEGIN, 1)[1].split(END, 1)[0].strip().splitlines()
    if not block:
        return None, [], []
    source = SOURCE.match(block[0])
    if source is None:
        return None, [], [f"{page}: the table does not name its results.json"]
    path = Path(source.group(1))
    return (path if path.is_absolute() else page.parent / path), block, []


def check_table(page: Path) -> list[str]:
    """Every number of each row of the page's table that its ``results.json`` does not hold for
    that figure, one problem a line (none: the table is the file's)."""
    path, block, problems = page_results(page)
    if path is None:
        return problems
    results = read_results(path)
    figures = {f["id"]: f for f in results["figures"]}
    problems = []
    for line in block[4:]:
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        figure = figures.get(cells[0])
        if figure is None:
            problems.append(f"{cells[0]}: no such figure in {path}")
            continue
        held = set(NUMBER.findall(" ".join(str(v) for v in figure.values() if isinstance(v, str))))
        held |= {n.lstrip("+") for n in held}
        for number in NUMBER.findall(" | ".join(cells[1:])):
            if number.lstrip("+") not in held:
                problems.append(f"{cells[0]}: {number} is not in {path}")
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m execution.reproduce.readme", description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, nargs="?", help="a results.json written by tlfd reproduce")
    parser.add_argument("--out", "--readme", dest="page", type=Path, default=RESULTS_PAGE, metavar="FILE",
                        help=f"the page to write the table into, between its markers (default {RESULTS_PAGE})")
    parser.add_argument("--check", type=Path, metavar="FILE", help="check a page's table against its results.json")
    args = parser.parse_args(argv)
    try:
        if args.check is not None:
            problems = check_table(args.check)
            path, _, _ = page_results(args.check)
            if path is not None:
                problems += stale_stages(read_results(path), path)
            print("\n".join(problems) or f"{args.check}: every number of the table is in its results.json, "
                  "and every stage behind them ran this checkout's code")
            return 1 if problems else 0
        if args.results is None:
            parser.error("give a RESULTS_JSON, or --check FILE")
        write_results_table(args.results, args.page)
        print(f"{args.page}: table written from {args.results}")
        return 0
    except UserError as error:
        print(f"readme: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
