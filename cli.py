"""The ``avgcn`` command: data management and evaluation on ETH/UCY (Social-GAN protocol).

Commands parse options and print; the work lives in ``avgcn.report``, ``avgcn.release`` and
``avgcn.data``. Expected failures (bad data, unknown model, unreadable path) end in one line
``error: <message>`` on stderr and exit code 1.
"""
from __future__ import annotations

import functools
import sys
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer
from typer.core import TyperGroup

from avgcn import __version__, release, report
from avgcn.config import NUM_SAMPLES, VARIANTS
from avgcn.data import DATA_ENV, DataError, bench_cache, clear_cache, resolve_data_dir, windows_cache_dir
from avgcn.evaluate import ModelError

# Typer's own usage errors are click exceptions; found through the MRO so that both the click
# Typer vendors (typer >= 0.2x) and the click package it used before do
_ClickException = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")


def one_line(message: object) -> str:
    """``message`` folded onto one line."""
    return " ".join(str(message).split())


class OneLineUsageErrors(TyperGroup):
    """Usage errors (bad option value, unknown command) as one line ``error: ...``, like the rest."""

    def main(self, *args, standalone_mode: bool = True, **kwargs):
        if not standalone_mode:
            return super().main(*args, standalone_mode=False, **kwargs)
        try:
            code = super().main(*args, standalone_mode=False, **kwargs)
        except _ClickException as e:
            if type(e).__name__ == "NoArgsIsHelpError":  # a bare group: show its help
                e.show()
                sys.exit(0)
            typer.echo(f"error: {one_line(e.format_message())} (see --help)", err=True)
            sys.exit(e.exit_code)
        except typer.Abort:
            typer.echo("error: aborted", err=True)
            sys.exit(1)
        sys.exit(code if isinstance(code, int) else 0)


app = typer.Typer(
    cls=OneLineUsageErrors,
    help="AVGCN pedestrian trajectory prediction (ICRA 2021 reimplementation) on ETH/UCY: "
    "check or download the Social-GAN data release and evaluate models (constant velocity, "
    "Social-GAN, AVGCN) with the Social-GAN best-of-20 protocol.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
data_app = typer.Typer(
    help="Check, download and cache the ETH/UCY data (Social-GAN release layout scene/split/*.txt).",
    no_args_is_help=True,
)
app.add_typer(data_app, name="data")

DataOpt = Annotated[Optional[Path], typer.Option(
    "--data", show_default=False,
    help=f"ETH/UCY folder holding scene/split/*.txt (default: ${DATA_ENV}, else the per-user cache "
    "where `avgcn data download` puts it).")]


class Format(str, Enum):
    table = "table"
    json = "json"


def user_errors(command):
    """Turn expected failures into one line ``error: ...`` on stderr and exit code 1."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except (DataError, ModelError, OSError) as e:
            typer.echo(f"error: {one_line(e) or type(e).__name__}", err=True)
            raise typer.Exit(1) from None

    return wrapper


def _version(value: bool) -> None:
    if value:
        typer.echo(f"avgcn {__version__}")
        raise typer.Exit()


@app.callback()
def main(version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True, help="Print the version and exit.")] = False) -> None:
    """AVGCN pedestrian trajectory prediction on ETH/UCY (Social-GAN protocol)."""


# ----------------------------------------------------------------------------- data


@data_app.command("check")
@user_errors
def data_check(data: DataOpt = None) -> None:
    """Validate all folds/splits and compare every file with the Social-GAN release.

    Prints windows and pedestrians per fold and split, then for each file whether it is
    byte-identical (sha256) to the release. Exits 1 if any split is invalid.
    """
    data_dir = resolve_data_dir(data)
    text, errors, identical = report.check_data(data_dir)
    typer.echo(text)
    for e in errors:
        typer.echo(f"error: {e}", err=True)
    if errors:
        raise typer.Exit(1)
    if not identical:
        typer.echo("note: not every file is the Social-GAN release's; numbers are not comparable "
                   "with published ones", err=True)


@data_app.command("download")
@user_errors
def data_download(
    data: DataOpt = None,
    url: Annotated[Optional[str], typer.Option(
        help="Archive to fetch instead of the Social-GAN release (a mirror of datasets.zip).",
        show_default=False)] = None,
    force: Annotated[bool, typer.Option(
        "--force", help="Download even if the folder already holds the identical release.")] = False,
) -> None:
    """Download the Social-GAN data release into the data folder.

    Fetches datasets.zip, extracts scene/split/*.txt and verifies every file's sha256. Needs
    network; offline, point --data or $AVGCN_DATA at a local copy instead.
    """
    data_dir = resolve_data_dir(data)
    if not force and all(s == release.IDENTICAL for s in release.compare_with_release(data_dir).values()):
        typer.echo(f"{data_dir} already holds the Social-GAN release (use --force to fetch again)")
        return

    def bar(total: int):
        return typer.progressbar(length=total, label="datasets.zip", file=sys.stderr)

    status = release.download(data_dir, url=url, progress=bar)
    typer.echo(f"{len(status)} files in {data_dir}, all identical to the Social-GAN release")


@data_app.command("clear-cache")
@user_errors
def data_clear_cache() -> None:
    """Delete the cached window arrays.

    The cache lies in $AVGCN_CACHE or the per-user cache; it is rebuilt from the text files on
    the next load.
    """
    n = clear_cache()
    typer.echo(f"removed {n} cached file(s) from {windows_cache_dir()}")


@data_app.command("bench")
@user_errors
def data_bench(
    data: DataOpt = None,
    repeat: Annotated[int, typer.Option(min=1, help="Runs per measurement; the median is shown.")] = 5,
) -> None:
    """Time cold and warm loads of the window cache.

    Loads univ test and all 15 splits with an empty (cold) and then a filled (warm) cache and
    prints the medians and their ratio. Cold runs use a temporary cache folder; yours is left
    alone.
    """
    result = bench_cache(resolve_data_dir(data), repeat)
    rows = [[name, f"{r['cold_s'] * 1e3:.1f}", f"{r['warm_s'] * 1e3:.1f}", f"{r['ratio']:.1f}x"]
            for name, r in result.items()]
    typer.echo(f"median of {repeat} runs\n"
               + report.text_table(["load", "cold ms", "warm ms", "cold/warm"], rows))


# ----------------------------------------------------------------------------- evaluation


@app.command("eval")
@user_errors
def eval_cmd(
    model: Annotated[str, typer.Option(
        "--model", "-m", help="Model(s), comma-separated: cv (constant velocity), sgan, avgcn.")] = "cv",
    scene: Annotated[str, typer.Option(
        "--scene", "-s", help="Test scene(s), comma-separated, or 'all' (eth,hotel,univ,zara1,zara2).")] = "all",
    data: DataOpt = None,
    samples: Annotated[int, typer.Option(
        "--samples", "-k", min=1, help="Samples per window K for best-of-K.")] = NUM_SAMPLES,
    seed: Annotated[int, typer.Option(help="First random seed.")] = 0,
    seeds: Annotated[int, typer.Option(
        min=1, help="Number of seeds (seed, seed+1, ...); the report gives their mean (std in JSON).")] = 1,
    variant: Annotated[str, typer.Option(
        help=f"AVGCN variant: {', '.join(VARIANTS)} (ablations of the paper's Table 3).")] = "avgcn",
    checkpoint: Annotated[Optional[Path], typer.Option(
        help="Model checkpoint (file or folder) instead of the model's default.", show_default=False)] = None,
    sgan_dir: Annotated[Optional[Path], typer.Option(
        envvar="AVGCN_SGAN_DIR", show_default=False,
        help="Folder with the official Social-GAN generators (sgan-models/, sgan-p-models/).")] = None,
    opt: Annotated[Optional[list[str]], typer.Option(
        "--opt", "-o", show_default=False,
        help="Extra model option KEY=VALUE, passed on to the model (repeatable), e.g. -o device=cuda.")] = None,
    fmt: Annotated[Format, typer.Option(
        "--format", help="table: text table; json: one JSON document on stdout.")] = Format.table,
) -> None:
    """Evaluate models on the test split of each scene (best-of-K ADE/FDE).

    Leave-one-out folds; the minimum over the K samples is taken per window, as in Social-GAN
    and the AVGCN paper. Progress goes to stderr, the table or JSON to stdout.
    """
    if variant not in VARIANTS:
        raise ModelError(f"unknown variant {variant!r}; valid variants: {', '.join(VARIANTS)}")
    models = report.split_list(model)
    if not models:
        raise ModelError("no model given; e.g. --model cv")
    options = {"variant": variant, "checkpoint": checkpoint, "sgan_dir": sgan_dir,
               **report.parse_options(opt or [])}
    result = report.run_eval(models, report.parse_scenes(scene), resolve_data_dir(data), samples,
                             list(range(seed, seed + seeds)), options, progress=True)
    typer.echo(report.to_json(result) if fmt is Format.json else report.eval_table(result))


if __name__ == "__main__":
    app()
