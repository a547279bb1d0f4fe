"""The ``sgnav report`` command (the comparison table of tracked runs, :mod:`sgnav.report`)."""

from sgnav import hookimpl


@hookimpl
def sgnav_register_commands():
    from sgnav.commands import Command

    return [Command("report", "compare tracked runs: SR/SPL/SoftSPL with intervals, paired tests, plots", run_report)]


def run_report(args: list[str]) -> int:
    from sgnav.report.command import run_report_command

    return run_report_command(args)
