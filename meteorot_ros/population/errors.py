"""The exceptions of the population package.

``CampaignError`` (a ValueError) for a campaign file, campaign folder or
request that is refused: a bad, unknown or missing key or value in a
campaign file (its message starts with the file and the key), a folder that
is not a campaign folder, holds another campaign or is being written by
another one, a report of a folder without results, a comparison with a
summary that lacks a configuration; one line that names what is refused.
``CampaignWriteError`` (an OSError) for campaign results that could not be
written (a full disk): the message names the file, the OS error and what
was kept. Any other exception out of a campaign is a fault of the code.
"""

from __future__ import annotations

__all__ = ["CampaignError", "CampaignWriteError"]


class CampaignError(ValueError):
    """A campaign file, folder or request that is refused; one line naming it."""


class CampaignWriteError(OSError):
    """Writing campaign results failed (e.g. ENOSPC); ``errno`` is the OS
    error's, ``strerror`` the one-line report (str(): "[Errno N] report")."""
