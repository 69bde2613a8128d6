"""The rig tab: the selected vehicle's dimensions and limits, edited live.

Dragging a value previews it (the vehicles on that rig re-solve each frame); letting go
puts one ReplaceRig command on the history. A limit left unticked means "no limit".
Ctrl+S writes the rig file with the take; "save as new rig" writes a copy elsewhere.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

from realtime.app import edit
from realtime.app.actions import Act, Request

if TYPE_CHECKING:
    from realtime.app.ui import UiView

# (section, field, label, speed, min, max, format); None min = no bound.
FIELDS = (
    ("dimensions", "wheelbase", "wheelbase", 0.01, 0.5, 20.0, "%.2f m"),
    ("dimensions", "track_front", "track front", 0.01, 0.3, 5.0, "%.2f m"),
    ("dimensions", "track_rear", "track rear", 0.01, 0.3, 5.0, "%.2f m"),
    ("dimensions", "wheel_radius_front", "wheel radius front", 0.005, 0.05, 2.0, "%.3f m"),
    ("dimensions", "wheel_radius_rear", "wheel radius rear", 0.005, 0.05, 2.0, "%.3f m"),
    ("dimensions", "ride_height", "ride height", 0.005, 0.0, 2.0, "%.3f m"),
    ("dimensions", "suspension_travel", "suspension travel", 0.005, 0.0, 1.0, "%.3f m"),
    ("limits", "max_speed_kmh", "max speed", 0.5, 1.0, 500.0, "%.1f km/h"),
    ("limits", "max_steer_deg", "max steer", 0.1, 1.0, 80.0, "%.1f deg"),
    ("limits", "turning_circle", "turning circle", 0.05, 2.0, 60.0, "%.2f m"),
    ("limits", "max_steer_rate_deg", "steering rate", 1.0, 1.0, 2000.0, "%.0f deg/s"),
    ("limits", "max_accel", "acceleration", 0.05, 0.1, 30.0, "%.2f m/s^2"),
    ("limits", "max_brake", "braking", 0.05, 0.1, 40.0, "%.2f m/s^2"),
    ("limits", "ackermann", "Ackermann", 0.01, 0.0, 1.0, "%.2f"),
    ("secondary", "pitch_limit_deg", "pitch limit", 0.05, 0.0, 20.0, "%.2f deg"),
    ("secondary", "roll_limit_deg", "roll limit", 0.05, 0.0, 20.0, "%.2f deg"),
    ("secondary", "yaw_limit_deg", "yaw limit", 0.05, 0.0, 20.0, "%.2f deg"),
    ("secondary", "frequency", "spring frequency", 0.01, 0.05, 10.0, "%.2f Hz"),
    ("secondary", "damping", "spring damping", 0.01, 0.0, 2.0, "%.2f"),
)
OPTIONAL = {"max_speed_kmh", "max_steer_deg", "turning_circle", "max_steer_rate_deg",
            "max_accel", "max_brake"}
DEFAULTS = {"max_speed_kmh": 120.0, "max_steer_deg": 35.0, "turning_circle": 11.0,
            "max_steer_rate_deg": 360.0, "max_accel": 4.0, "max_brake": 8.0}


def set_field(rig, section: str, name: str, value: float | None):
    """A copy of ``rig`` with one field changed (max steer and turning circle exclude
    each other: setting one clears the other, as the rig file allows only one)."""
    changes: dict[str, Any] = {name: value}
    if section == "limits" and value is not None:
        if name == "max_steer_deg":
            changes["turning_circle"] = None
        elif name == "turning_circle":
            changes["max_steer_deg"] = None
    return replace(rig, **{section: replace(getattr(rig, section), **changes)})


def rig_panel(imgui: Any, view: UiView, out: list, owner: Any) -> None:
    """The rig tab's contents (inside the vehicle window)."""
    from realtime.app.viewport import PanelEdit

    i = view.selected
    shown = view.shown.rigs[i]
    file = view.doc.rig_files[i]
    imgui.text(f"rig: {shown.name}")
    sharing = len(view.doc.tracks_of(file))
    if sharing > 1:
        imgui.text_disabled(f"shared by {sharing} vehicles")
    section_now = None
    for section, name, label, speed, low, high, fmt in FIELDS:
        if section != section_now:
            imgui.separator_text(section)
            section_now = section
        value = getattr(getattr(shown, section), name)
        new: float | None | bool = False  # False: unchanged
        toggled = False
        if name in OPTIONAL:
            clicked, on = imgui.checkbox(f"##on{name}", value is not None)
            if clicked and on != (value is not None):
                new, toggled = (DEFAULTS[name] if on else None), True
            imgui.same_line()
        imgui.begin_disabled(value is None)
        imgui.set_next_item_width(120)
        changed, dragged = imgui.drag_float(label, float(value) if value is not None else 0.0,
                                            speed, low, high, fmt)
        imgui.end_disabled()
        final = imgui.is_item_deactivated_after_edit()
        if changed and value is not None:
            new = min(max(dragged, low), high)
        if new is not False:
            rig = set_field(shown, section, name, new)
            out.append(PanelEdit(edit.change_rig(view.doc, file, rig, f"set {label}"),
                                 final=final or toggled))
        elif final and shown != view.doc.rigs[i]:
            out.append(PanelEdit(edit.change_rig(view.doc, file, shown, f"set {label}"), True))
    imgui.separator()
    if imgui.button("Save (Ctrl+S)"):
        out.append(Request(Act.SAVE))
    imgui.set_next_item_width(180)
    _, owner._rig_path = imgui.input_text_with_hint("##rigpath", "new rig's file name",
                                                    owner._rig_path)
    imgui.same_line()
    if imgui.button("save as new rig"):
        out.append(Request(Act.SAVE_RIG_AS, owner._rig_path))
