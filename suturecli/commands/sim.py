"""`suture sim`: the plan under robot dynamics (PyBullet plant, computed torque, online RCM loop)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import OUT_HELP, handle_errors, resolve_task_path, stderr_is_tty

# The CLI option behind each override (errors in a value name the option, not the task key).
OPTION_FLAGS = {"control": "--control", "rate_hz": "--rate", "kp": "--kp", "kd": "--kd", "mass_scale": "--mass-scale",
                "joint_damping": "--joint-damping", "sensor_noise": "--sensor-noise", "seed": "--seed",
                "payload_kg": "--payload", "friction_nm": "--friction", "needle_radius_scale": "--needle-radius-scale"}
_TASK = "the task's"


@handle_errors
def sim(
    task: Annotated[Path | None, typer.Argument(
        help="Task YAML file or bundled task name (default: the bundled single-stitch task).", show_default=False,
        metavar="TASK")] = None,
    out: Annotated[Path | None, typer.Option("--out", help=OUT_HELP.format(command="sim"))] = None,
    control: Annotated[str | None, typer.Option(
        "--control", help="Outer loop: task (the online RCM controller) or joint (track the planned joints).",
        show_default=f"{_TASK} sim.control, task", metavar="task|joint")] = None,
    gui: Annotated[bool, typer.Option("--gui/--headless", help="Open PyBullet's GUI (when a display exists).")] = False,
    rate_hz: Annotated[float | None, typer.Option(
        "--rate", help="Control and physics rate [Hz].", show_default=f"{_TASK} sim.rate_hz, 1000")] = None,
    kp: Annotated[float | None, typer.Option(
        "--kp", help="Computed-torque Kp for every joint [1/s^2].",
        show_default=f"{_TASK} sim.kp, 2.25e4 on q1..q5, 4e4 on q6..q8")] = None,
    kd: Annotated[float | None, typer.Option(
        "--kd", help="Computed-torque Kd for every joint [1/s].",
        show_default=f"{_TASK} sim.kd, 300 on q1..q5, 400 on q6..q8")] = None,
    mass_scale: Annotated[float | None, typer.Option(
        "--mass-scale", help="Plant masses and inertias x this.", show_default=f"{_TASK} sim.plant, 1")] = None,
    joint_damping: Annotated[float | None, typer.Option(
        "--joint-damping", help="Plant damping on every joint [N m s/rad].", show_default=f"{_TASK} sim.plant, 0")] = None,
    sensor_noise: Annotated[float | None, typer.Option(
        "--sensor-noise", help="Joint angle noise SD [rad].", show_default=f"{_TASK} sim.plant, 0")] = None,
    seed: Annotated[int | None, typer.Option(
        "--seed", help="Seed of the sensor noise.", show_default=f"{_TASK} sim.plant, 0")] = None,
    payload_kg: Annotated[float | None, typer.Option(
        "--payload", help="Extra mass at the jaw tip [kg].", show_default=f"{_TASK} sim.plant, 0")] = None,
    friction_nm: Annotated[float | None, typer.Option(
        "--friction", help="Coulomb friction per joint [N m].", show_default=f"{_TASK} sim.plant, 0")] = None,
    needle_radius_scale: Annotated[float | None, typer.Option(
        "--needle-radius-scale", help="Real needle radius / planned: the tissue feels a needle off the plan's arc.",
        show_default=f"{_TASK} sim.plant, 1")] = None,
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Skip the PNG figures.")] = False,
) -> None:
    """Simulate a plan under dynamics with computed torque (PyBullet, headless by default).

    Exit 0 within sim.acceptance, 1 infeasible, diverged or outside it (outputs still written), 2 malformed
    task or option.

    Example: suture sim three-throw --control joint --out out/
    """
    from ..reports.terminal import print_summary
    from ..workflows.sim_job import execute_sim

    path = resolve_task_path(task)
    overrides = {"control": control, "rate_hz": rate_hz, "kp": kp, "kd": kd,
                 "mass_scale": mass_scale, "joint_damping": joint_damping, "sensor_noise": sensor_noise, "seed": seed,
                 "payload_kg": payload_kg, "friction_nm": friction_nm, "needle_radius_scale": needle_radius_scale}
    if stderr_is_tty():
        from ..reports.progress import ProgressBar

        # fed by the simulation loop every few hundred steps; it ends at the last one, before the figures (a fork)
        with ProgressBar(f"sim {path.stem}", percent=True, refresh_per_second=5) as bar:
            bar.start(1)
            summary = execute_sim(path, out, gui=gui, figures=not no_figures, progress=bar, option_names=OPTION_FLAGS,
                                  **overrides)
    else:
        summary = execute_sim(path, out, gui=gui, figures=not no_figures, option_names=OPTION_FLAGS, **overrides)
    if gui and not summary["gui_shown"]:
        typer.echo("warning: --gui: no display found, ran headless", err=True)
    if summary["plan_torque_demand_ratio"] > 1.0:
        typer.echo(f"warning: the plan needs {summary['plan_torque_demand_ratio']:.2f} x the effort limit of "
                   f"{summary['plan_torque_demand_joint']} from this plant (sim.plant); no controller can track it",
                   err=True)
    print_summary(summary, title=f"sim: {summary['task']} ({summary['control']} control)")
    if not summary["ok"]:
        typer.echo("error: simulation outside acceptance limits: " + "; ".join(summary["failures"]), err=True)
        raise typer.Exit(1)
