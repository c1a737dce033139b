"""auto_tune in the planner: the monitor's report of each of its moves is evidence for
``natural_frequency`` and ``damping_ratio`` (the rules: ``core.calibration``), applied between moves."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter

from ...io.move_info import level_of, values_of
from .. import qos, status


class AutoTune:
    """Listens to ``residual_oscillation`` for ``node``; ``idle()`` says the robot is not moving."""

    def __init__(self, node, idle):
        self._node, self._idle = node, idle
        self._expected: set[str] = set()  # residual_oscillation names of the moves this planner streamed
        self._pending: list = []  # identifications waiting for the robot to be idle
        self.updates, self.ignored, self.last = 0, 0, ""  # its decisions so far, and the last one
        node.create_subscription(DiagnosticStatus, "residual_oscillation", self._on_report, qos.RECORDS)

    def _p(self, name: str):
        return self._node.get_parameter(name).value

    def expect(self, name: str) -> None:
        """A move of this planner is streaming: its report, under ``name``, may tune."""
        self._expected.add(name)

    def _on_report(self, report: DiagnosticStatus) -> None:
        """The monitor's report of a move: evidence for auto_tune, if it is one of ours and good."""
        if not self._p("auto_tune") or report.name not in self._expected:
            return
        self._expected.discard(report.name)
        log = self._node.get_logger()
        from ...core.calibration import tuning_evidence  # here: scipy.signal costs a planner 0.35 s at start-up

        evidence = tuning_evidence(
            values_of(report),
            level_of(report.level) == status.ERROR,
            report.message,
            self._p("tune.min_fit_quality"),
            self._p("tune.min_amplitude_mm"),
        )
        if isinstance(evidence, str):
            self.ignored += 1
            self.last = f"{report.name}: no update, {evidence}"
            log.info(f"auto_tune: {self.last}")
            return
        self._pending.append((report.name, evidence))
        if self._idle():
            self.apply()
        else:
            log.info(f"auto_tune: {report.name}: update waits for the running move to end")

    def apply(self) -> None:
        """Step natural_frequency and damping_ratio towards the latest good identification, through
        the parameter services' own path (so set_parameters callbacks, ros2 param and bags see it)."""
        if not self._pending or not self._idle():
            return
        name, ev = self._pending[-1]
        self._pending.clear()
        step, k_old, z_old = self._p("tune.max_step"), self._p("natural_frequency"), self._p("damping_ratio")
        from ...core.calibration import tuned

        k_new, z_new = tuned(k_old, z_old, ev, step)
        results = self._node.set_parameters(
            [Parameter("natural_frequency", value=float(k_new)), Parameter("damping_ratio", value=float(z_new))]
        )
        log = self._node.get_logger()
        if all(r.successful for r in results):
            self.updates += 1
            self.last = (
                f"{name}: natural_frequency {k_old:.6g} -> {k_new:.6g} rad/s, damping_ratio {z_old:.4g} -> "
                f"{z_new:.4g} (identified k = {ev.natural_frequency:.6g} rad/s, zeta = "
                f"{ev.damping_ratio:.4g}, R^2 = {ev.r2:.4f}, residual ±{ev.amplitude_mm:.3g} mm; step bound "
                f"{100 * step:g} %)"
            )
            log.info(f"auto_tune: {self.last}")
        else:
            self.ignored += 1
            self.last = f"{name}: update refused: {'; '.join(r.reason for r in results)}"
            log.warning(f"auto_tune: {self.last}")

    def values(self) -> dict:
        """Its decisions for the planner's diagnostics: updates made, reports that changed nothing, the last."""
        return {"auto_tune_updates": self.updates, "auto_tune_ignored": self.ignored, "auto_tune_last": self.last}
