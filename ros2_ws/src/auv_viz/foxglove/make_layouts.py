"""Writes the Foxglove layouts of this folder (README.md here says what they show).

    python make_layouts.py                          # fleet-2.json and fleet-3.json, here
    python make_layouts.py auv0 auv1 auv2 auv3 -o fleet-4.json

A layout names topics, so it is made for a fleet: ``fleet-2.json`` for auv0, auv1 (the test
missions), ``fleet-3.json`` for auv0..auv2 (the paper's missions). The file is the app's
layout format (``configById`` + ``layout``, as "Export..." writes it and "Import from file..."
reads it). Series of ``/scene/links`` follow ``auv_viz.scene.links`` and ``LINK_FIELDS``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from auv_viz.scene import LINK_FIELDS, PALETTE, links

HERE = Path(__file__).resolve().parent
FLEETS = {'fleet-2.json': ('auv0', 'auv1'), 'fleet-3.json': ('auv0', 'auv1', 'auv2')}
AXES = ('x', 'y', 'z')  # control/error names x, y, z, yaw: position[0..2] are these


def hex_colour(k: int) -> str:
    """Vehicle ``k``'s palette colour as ``#rrggbb``."""
    r, g, b, _ = PALETTE[k % len(PALETTE)]
    return '#{:02x}{:02x}{:02x}'.format(*(round(255 * c) for c in (r, g, b)))


def series(value: str, label: str, k: int) -> dict:
    """A Plot panel series: message path ``value``, legend ``label``, vehicle ``k``'s colour."""
    return {'value': value, 'label': label, 'enabled': True, 'color': hex_colour(k),
            'timestampMethod': 'receiveTime'}


def plot(title: str, paths: list[dict], *, y_min: float | None = None,
         y_max: float | None = None) -> dict:
    """A Plot panel's config: ``title``, its series ``paths`` and optional fixed y limits."""
    out = {'title': title, 'paths': paths, 'showXAxisLabels': True, 'showYAxisLabels': True,
           'showLegend': True, 'legendDisplay': 'floating', 'showPlotValuesInLegend': True,
           'isSynced': True, 'xAxisVal': 'timestamp', 'sidebarDimension': 240}
    if y_min is not None:
        out['minYValue'] = y_min
    if y_max is not None:
        out['maxYValue'] = y_max
    return out


def three_d(names: tuple[str, ...]) -> dict:
    """The fleet in map (z up, so depth is down), the camera on the leader's position."""
    topics: dict[str, dict] = {'/scene': {'visible': True}, '/obstacles': {'visible': False}}
    topics.update({f'/{n}/path': {'visible': False} for n in names})  # /scene draws them
    return {
        'cameraState': {'perspective': True, 'distance': 90.0, 'phi': 60.0,
                        'thetaOffset': 45.0, 'target': [0, 0, 0], 'targetOffset': [0, 0, 0],
                        'targetOrientation': [0, 0, 0, 1], 'fovy': 45.0, 'near': 0.5,
                        'far': 5000.0},
        'followMode': 'follow-position',
        'followTf': f'{names[0]}/ground_truth/base_link_frd',
        'fixedFrame': 'map',
        'scene': {'transforms': {'showLabel': False, 'axisScale': 3.0},
                  'labelScaleFactor': 1.0},
        'transforms': {},
        'topics': topics,
        'layers': {'surface': {'layerId': 'foxglove.Grid', 'instanceId': 'surface',
                               'label': 'sea surface (z = 0)', 'visible': True,
                               'frameId': 'map_ned', 'size': 500, 'divisions': 20,
                               'lineWidth': 1, 'color': '#248eff66',
                               'position': [250, 250, 0], 'rotation': [0, 0, 0]}},
        'publish': {'type': 'point', 'poseTopic': '/move_base_simple/goal',
                    'pointTopic': '/clicked_point', 'poseEstimateTopic': '/initialpose'},
        'imageMode': {},
    }


def layout(names: tuple[str, ...]) -> dict:
    """The layout of a fleet (leader first): 3D scene | tabs of plots."""
    config: dict[str, dict] = {'3D!fleet': three_d(names)}
    for i, axis in enumerate(AXES):
        config[f'Plot!error_{axis}'] = plot(
            f'tracking error {axis} [m] (control/error)',
            [series(f'/{n}/control/error.position[{i}]', f'{n} e_{axis}', k)
             for k, n in enumerate(names)])
    config['Plot!formation'] = plot(
        'formation error |(p_i - p_0) - (o_i - o_0)| [m]',
        [series(f'/scene/formation_error.data[{k - 1}]', n, k)
         for k, n in enumerate(names) if k > 0], y_min=0.0)
    config['Plot!theta'] = plot(
        'theta: nominal time along the path [s]',
        [series(f'/scene/theta.data[{k}]', n, k) for k, n in enumerate(names)])
    width, delivery = len(LINK_FIELDS), LINK_FIELDS.index('delivery')
    config['Plot!links'] = plot(
        'link delivery: delivered / sent since start',
        [series(f'/scene/links.data[{i * width + delivery}]', f'{a} -> {b}', i)
         for i, (a, b) in enumerate(links(names))], y_min=0.0, y_max=1.0)
    config['Tab!plots'] = {'activeTabIdx': 0, 'tabs': [
        {'title': 'tracking (Figs. 14-16)', 'layout': {
            'first': 'Plot!error_x', 'direction': 'column', 'splitPercentage': 33.3,
            'second': {'first': 'Plot!error_y', 'second': 'Plot!error_z',
                       'direction': 'column', 'splitPercentage': 50}}},
        {'title': 'formation', 'layout': {'first': 'Plot!formation', 'second': 'Plot!theta',
                                          'direction': 'column', 'splitPercentage': 50}},
        {'title': 'links', 'layout': 'Plot!links'},
    ]}
    return {'configById': config, 'globalVariables': {}, 'userNodes': {},
            'playbackConfig': {'speed': 1.0},
            'layout': {'first': '3D!fleet', 'second': 'Tab!plots', 'direction': 'row',
                       'splitPercentage': 60}}


def text(names: tuple[str, ...]) -> str:
    """The layout file's JSON text for the fleet ``names`` (leader first)."""
    return json.dumps(layout(names), indent=2) + '\n'


def main(argv: list[str] | None = None) -> int:
    """Write the layout of the fleet named on the command line, else both shipped layouts here.

    The named fleet's goes to ``-o`` (default ``fleet-N.json``); the shipped ones to this
    folder. Returns 0.
    """
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('vehicles', nargs='*', help='fleet names, leader first')
    ap.add_argument('-o', '--output', type=Path, help='layout file to write')
    opts = ap.parse_args(argv)
    if opts.vehicles:
        out = opts.output or Path(f'fleet-{len(opts.vehicles)}.json')
        out.write_text(text(tuple(opts.vehicles)))
        return 0
    for name, fleet in FLEETS.items():
        (HERE / name).write_text(text(fleet))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
