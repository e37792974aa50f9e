"""``roughcontact plot``: figures of a result file (PNG, PDF or SVG by extension)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from roughcli.cli._app import app, guarded, stderr_console

__all__ = ["plot"]


@app.command()
def plot(
    result: Annotated[Path, typer.Argument(help="Result file (.nc) written by `roughcontact` solve, sweep or batch.",
                                           show_default=False)],
    output: Annotated[Path | None, typer.Option("-o", "--output", help="Figure file: .png, .pdf or .svg (default: <result stem>.png next to the result file, or <result stem>.y<Y>.png with --section).")] = None,
    section: Annotated[float | None, typer.Option(help="y of one solved section in mm: the paper's gap and pressure figure (needs solve --fields). Without it (the default): the overview page.")] = None,
    absolute: Annotated[bool, typer.Option(help="Section figure in physical units (mm, MPa) instead of the paper's normalisation.")] = False,
    stress: Annotated[bool, typer.Option("--stress", help="With --section: the von Mises field under the section (needs solve --stress --fields).")] = False,
    contact_law: Annotated[bool, typer.Option("--contact-law", help="A sweep file: p_c(h/sigma) with the Greenwood-Tripp and power fits, and conductance against load (default: <result stem>.law.png next to the result).")] = False,
    dpi: Annotated[float, typer.Option(help="Resolution of PNG output, dots per inch.")] = 150.0,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing figure file.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Do not print the written path.")] = False,
    debug: Annotated[bool, typer.Option(help="Show tracebacks.")] = False,
):
    """Plot a result: the overview page, or one section with --section Y."""
    from roughcli.cli._app import fail
    from roughcli.plots import (
        check_figure_path,
        default_plot_path,
        open_result,
        overview_figure,
        require_fields,
        save_figure,
        section_figure,
    )

    if absolute and section is None:
        fail("--absolute applies to the section figure: give --section Y as well")
    if stress and section is None:
        fail("--stress draws the field under one section: give --section Y as well")
    if not 10 <= dpi <= 1200:
        fail(f"--dpi must be between 10 and 1200, got {dpi:g}")
    out = output if output is not None else default_plot_path(result, section)
    if stress and output is None:
        out = out.with_name(f"{out.stem}.stress{out.suffix}")
    if contact_law and output is None:
        out = out.with_name(f"{out.stem}.law{out.suffix}")
    guarded(debug, check_figure_path, out, overwrite)
    ds = guarded(debug, open_result, result)
    from roughcli.results.curves import is_sweep

    if is_sweep(ds) and section is not None:
        fail("--section applies to solve results: a sweep file gives the curves page")

    def _figure():
        if contact_law:
            from roughcli.plots.lubrication_laws import contact_law_figure

            return contact_law_figure(ds)
        if is_sweep(ds):
            from roughcli.plots.curves import curves_figure

            return curves_figure(ds)
        from roughcli.results.areal import is_areal

        if is_areal(ds):
            from roughcli.plots.areal import areal_figure

            if section is not None:
                fail("--section applies to section results: an areal result's plot is its "
                     "pressure map (drop --section)")
            return areal_figure(ds)
        if section is None:
            from roughcli.results.inputs import result_heightmap

            heightmap, why = result_heightmap(ds)
            return overview_figure(ds, heightmap, missing_reason=why)
        require_fields(ds)
        if stress:
            from roughcli.plots.section import select_section
            from roughcli.plots.stress import von_mises_figure

            return von_mises_figure(ds, select_section(ds, section))
        return section_figure(ds, section, absolute=absolute)

    from roughcli.results.flow import has_flow_factors

    flow_out = None
    if is_sweep(ds) and has_flow_factors(ds):  # a second figure: the flow factors
        from roughcli.plots.lubrication import flow_factor_figure, flow_figure_path

        flow_out = flow_figure_path(out)
        guarded(debug, check_figure_path, flow_out, overwrite)
    fig = guarded(debug, _figure)
    written = guarded(debug, save_figure, fig, out, dpi=dpi, overwrite=overwrite)
    if not quiet:
        stderr_console().print(f"wrote {written}", markup=False)
    if flow_out is not None:
        written = guarded(debug, save_figure, guarded(debug, flow_factor_figure, ds), flow_out,
                          dpi=dpi, overwrite=overwrite)
        if not quiet:
            stderr_console().print(f"wrote {written}", markup=False)
