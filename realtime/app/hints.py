"""What the program says when a hotkey does nothing where it is pressed.

A key of play or edit mode pressed while driving, recording or dragging (or of edit mode
in play mode) is not silently dropped: E while driving leaves the drive for edit mode
(what the user asked for); anything else says in the message line why not and what to
do first ("Enter stops driving first"). The driving keys (throttle, steering, ...) are
the drive's own.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from realtime.app.actions import Act, key_text

if TYPE_CHECKING:
    from realtime.app.events import KeyPress
    from realtime.app.loop import App


def unavailable(app: App, press: KeyPress) -> None:
    """A hotkey of play or edit mode pressed while driving, recording or dragging, or of
    edit mode in play mode: E while driving leaves the drive for edit mode; anything
    else says on screen what to do first (never silence). The driving keys are the
    drive's own."""
    context = app.context()
    if context == "play":
        act = app.actions.resolve(press.key, press.mods, "edit")
        if act is not None:
            first = (app.actions.keys_for(Act.EDIT) or ["E"])[0]
            app.say(f"{key_text(press.key, press.mods)} ({act.value.replace('_', ' ')}) "
                    f"works in edit mode: {first} first (or click a key)")
        return
    if context not in ("drive", "record", "drag"):
        return
    if context != "drag" and any(press.key in keys
                                 for keys in app.poller.mapper.keys.values()):
        return
    act = app.actions.resolve(press.key, press.mods, "edit") \
        or app.actions.resolve(press.key, press.mods, "play")
    if act is None:
        return
    if context == "drive" and act is Act.EDIT:
        app.set_mode("edit")
        app.say("stopped driving: edit mode (click a key to select it)")
        return
    first = {"drive": app.actions.keys_for(Act.DRIVE)[:1] or ["Esc"],
             "record": app.actions.keys_for(Act.RECORD)[:1] or ["Esc"]}
    how = {"drive": f"{first['drive'][0]} stops driving first",
           "record": f"{first['record'][0]} stops recording first",
           "drag": "click or Enter confirms it first, Esc cancels"}[context]
    doing = {"drive": "driving", "record": "recording",
             "drag": f"a {app.viewport.op.kind}" if app.viewport.op else "a drag"}
    app.say(f"{key_text(press.key, press.mods)} ({act.value.replace('_', ' ')}) does "
            f"nothing during {doing[context]}: {how}")
