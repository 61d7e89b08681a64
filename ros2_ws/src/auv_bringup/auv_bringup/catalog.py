"""The missions this package ships, found by name (``paper-rich-different-sources``).

Mission files live in ``share/auv_bringup/missions`` of the install (the package's source tree in
an editable install). The launcher, the benchmarks and the campaign tool resolve names here and
hand every node a path; nodes never look names up themselves.
"""

from __future__ import annotations

from pathlib import Path

from auv_planner.scenario import find_data_file, shipped_files

PAPER_MISSIONS = (
    'paper-moderate-same-source',
    'paper-moderate-different-sources',
    'paper-rich-same-source',
    'paper-rich-different-sources',
)
#: Each paper mission over the acoustic TDMA channel, otherwise the same mission.
ACOUSTIC_TWINS = tuple(f'{name}-acoustic' for name in PAPER_MISSIONS)
#: Missions beyond the paper's cube: a fleet that starts farther apart than the acoustic
#: modem's critical range (500 m), so range loss drops packets until the fleet closes in.
WIDE_AREA_MISSIONS = ('wide-area-acoustic',)
#: Each acoustic twin with navigation on the vehicles' own sensors (an INS/DVL filter and
#: USBL fixes) instead of the truth, otherwise the same mission.
NAVIGATION_TWINS = tuple(f'{name}-ins' for name in PAPER_MISSIONS)
#: A survey that leaves the USBL station's range for a stretch.
SURVEY_MISSIONS = ('survey-ins',)
#: Paper missions in a world that moves: obstacles off the chart (submersibles crossing the
#: path, a pop-up), seen through each vehicle's sonar and re-planned around in the lockstep.
DYNAMIC_MISSIONS = ('paper-moderate-same-source-uncharted', 'paper-rich-same-source-traffic')
#: Every shipped mission by name, as :func:`shipped_missions` finds their files.
SHIPPED_MISSIONS = (PAPER_MISSIONS + ACOUSTIC_TWINS + WIDE_AREA_MISSIONS + NAVIGATION_TWINS
                    + SURVEY_MISSIONS + DYNAMIC_MISSIONS)


def find_mission(name: str | Path) -> Path:
    """An existing path as it is; else the shipped mission of that name (``.yaml`` optional).

    A name that matches nothing comes back unchanged, so the mission reader says "no such file".
    """
    return find_data_file(name, 'missions', package='auv_bringup')


def shipped_missions() -> list[Path]:
    """Every mission file shipped with the package, sorted by name."""
    return shipped_files('missions', package='auv_bringup')
