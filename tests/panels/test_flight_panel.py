"""The flight panels' shared part (panels/flight_panel.py): the status is shown as text."""
import ipywidgets as widgets

from multirotor_lib.panels.flight_panel import FlightPanel


class _Stub(FlightPanel):
    """A flight panel whose flight is a fixed status, as simulate's divergence report words it."""

    def fly(self, settings):
        return None, f"diverged: |p| < 1000 m no longer holds at t = {settings['t']:.1f} s"

    def _draw(self, flight, settings):
        self.live.show()


def test_a_status_with_a_less_than_sign_is_shown_as_text_not_as_a_tag():
    panel = _Stub({"t": widgets.FloatSlider(value=2.0, min=0.0, max=5.0)}, max_points=100, figsize=(2, 1))
    assert panel.status.value == "<b>diverged: |p| &lt; 1000 m no longer holds at t = 2.0 s</b>"
