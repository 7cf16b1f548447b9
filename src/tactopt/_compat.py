"""Small shims around third-party packages."""

from __future__ import annotations


def import_gymnasium_robotics():
    """Import gymnasium_robotics without its import-time stderr notice.

    gymnasium-robotics 1.4.2 prints a notice about the *Adroit* envs' reward change on
    every import (via ``farama_notifications``). It does not concern the Shadow Hand envs
    and it would clutter every CLI command's output, so we drop that one entry first.
    """
    try:
        import farama_notifications

        farama_notifications.notifications.pop("gymnasium_robotics", None)
    except Exception:  # the notice is cosmetic; never fail on it
        pass
    import gymnasium_robotics

    return gymnasium_robotics
