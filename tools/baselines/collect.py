#!/usr/bin/python3
"""Collects the rows of reports/external from a run_all.sh output folder: one row per real system's replay
(OUT/{dlio,fastlio}_SCENARIO: summary.txt, score/metrics.json, evo_check.txt) and one per strategy of the project's
own run on the same bag (OUT/kfsim_SCENARIO/metrics.json). CSV on stdout.

  collect.py OUT
"""
import csv
import glob
import json
import os
import re
import sys

COLUMNS = ['scenario', 'layout', 'system', 'kind', 'scans_in_bag', 'poses_scored', 'keyframes',
           'keyframes_per_submap', 'ate_se3_rmse_m', 'ate_4dof_rmse_m', 'ate_origin_rmse_m', 'tilt_rmse_deg_4dof',
           'rpe_kitti_percent', 'rpe_short_percent', 'path_length_m', 'estimate_path_length_m', 'ms_per_scan',
           'ms_per_scan_what', 'peak_rss_mib', 'evo_ape_rmse_m', 'evo_agrees_6_digits', 'notes']


def read_evo_check(path, row):
    """evo_check.sh's verdict in @p path (if it exists) into the row's evo columns."""
    if not os.path.isfile(path):
        return
    t = open(path).read()
    r = re.search(r'evo_ape -a rmse\s+(\S+)', t)
    row['evo_ape_rmse_m'] = fmt(float(r.group(1))) if r else ''
    row['evo_agrees_6_digits'] = 'yes' if ' agree:' in t else ('no' if 'DIFFER' in t else 'evo failed')


def g(d, *path):
    for p in path:
        if d is None:
            return None
        d = d.get(p) if isinstance(d, dict) else None
    return d


def fmt(v, digits=6):
    if v is None:
        return ''
    if isinstance(v, float):
        return '%.*g' % (digits, v)
    return str(v)


def rpe_short(m):
    s = g(m, 'rpe', 'short')
    if isinstance(s, dict):
        return s.get('translation_percent')
    return None


def metric_cells(m):
    return {
        'ate_se3_rmse_m': fmt(g(m, 'ate', 'se3_aligned', 'rmse_m')),
        'ate_4dof_rmse_m': fmt(g(m, 'ate', 'position_yaw_aligned', 'rmse_m')),
        'ate_origin_rmse_m': fmt(g(m, 'ate', 'origin_aligned', 'rmse_m')),
        'tilt_rmse_deg_4dof': fmt(g(m, 'ate', 'position_yaw_aligned', 'tilt_rmse_deg')),
        'rpe_kitti_percent': fmt(g(m, 'rpe', 'kitti', 'translation_percent')),
        'rpe_short_percent': fmt(rpe_short(m)),
        'path_length_m': fmt(g(m, 'path_length_m'), 5),
        'estimate_path_length_m': fmt(g(m, 'estimate_path_length_m'), 5),
    }


def layout_of(scenario):
    return 'staggered_zero' if scenario.endswith('_staggered') else 'destaggered_nan'


def main(out):
    rows = []
    for d in sorted(glob.glob(os.path.join(out, '*_*'))):
        base = os.path.basename(d)
        system, _, scenario = base.partition('_')
        if system in ('dlio', 'fastlio') and os.path.isfile(os.path.join(d, 'summary.txt')):
            summary = dict(l.rstrip('\n').split(' = ', 1) for l in open(os.path.join(d, 'summary.txt')) if ' = ' in l)
            row = {'scenario': scenario.replace('_staggered', ''), 'layout': layout_of(scenario),
                   'system': {'dlio': 'DLIO (real, fc8d183)', 'fastlio': 'FAST-LIO2 (real, 7cc4175)'}[system],
                   'kind': 'external', 'scans_in_bag': summary.get('scans_in_bag', ''),
                   'ms_per_scan': summary.get('cpu_ms_per_scan', ''),
                   'ms_per_scan_what': 'node CPU time (user+sys, all its threads, OMP_NUM_THREADS=1) / scans in bag',
                   'peak_rss_mib': fmt(int(summary['peak_rss_kib']) / 1024.0, 4) if summary.get('peak_rss_kib') else '',
                   'keyframes': summary.get('keyframes', ''),
                   'keyframes_per_submap': '', 'notes': []}
            row['notes'].append('scans processed %s' % summary.get('scans_processed', '?'))
            if summary.get('odom_tum'):
                row['notes'].append('odometry messages ' + summary['odom_tum'])
            if summary.get('node_alive_at_end') != 'yes':
                row['notes'].append('node died during the replay')
            mfile = os.path.join(d, 'score', 'metrics.json')
            if summary.get('score_rc') == '0' and os.path.isfile(mfile):
                mj = json.load(open(mfile))
                m = mj['strategies'][0]['metrics']
                row.update(metric_cells(m))
                row['poses_scored'] = fmt(g(mj, 'input', 'scored_poses'))
            else:
                row['notes'].append('kfsim score failed: rc %s' % summary.get('score_rc'))
            read_evo_check(os.path.join(d, 'evo_check.txt'), row)
            row['notes'] = '; '.join(row['notes'])
            rows.append(row)
            tf_metrics = os.path.join(d, 'score_tf', 'metrics.json')
            if system == 'dlio' and os.path.isfile(tf_metrics):
                # the same run scored on DLIO's per-scan poses (/tf odom -> base_link, one per scan processed)
                mj = json.load(open(tf_metrics))
                tf_row = dict(row)
                tf_row['system'] = 'DLIO (real, fc8d183) per-scan /tf'
                tf_row.update(metric_cells(mj['strategies'][0]['metrics']))
                tf_row['poses_scored'] = fmt(g(mj, 'input', 'scored_poses'))
                tf_row['evo_ape_rmse_m'] = tf_row['evo_agrees_6_digits'] = ''
                read_evo_check(os.path.join(d, 'evo_check_tf.txt'), tf_row)
                tf_row['notes'] = 'same replay as the row above, scored on the /tf poses (one per scan processed)'
                rows.append(tf_row)
        elif system == 'kfsim' and os.path.isfile(os.path.join(d, 'metrics.json')):
            mj = json.load(open(os.path.join(d, 'metrics.json')))
            for s in mj['strategies']:
                m = s['metrics']
                row = {'scenario': scenario, 'layout': 'destaggered_nan', 'system': 'kfsim ' + s['name'],
                       'kind': 'ours (kfsim run --bag)', 'scans_in_bag': fmt(m.get('scans')),
                       'poses_scored': fmt(m.get('scans')),
                       'keyframes': fmt(g(m, 'keyframes', 'count')),
                       'keyframes_per_submap': fmt(g(m, 'submap_keyframes', 'mean'), 4),
                       'ms_per_scan': fmt(g(m, 'time_ms', 'total_cpu', 'mean') or g(m, 'time_ms', 'total', 'mean'), 4),
                       'ms_per_scan_what': 'time_ms.total_cpu mean (one thread)' if g(m, 'time_ms', 'total_cpu')
                       else 'time_ms.total mean',
                       'peak_rss_mib': fmt(mj.get('peak_rss_bytes', 0) / 1048576.0, 4) + ' (whole run, all strategies)',
                       'notes': 'not ok scans %s' % m.get('scans_not_ok')}
                row.update(metric_cells(m))
                rows.append(row)
    w = csv.DictWriter(sys.stdout, fieldnames=COLUMNS, lineterminator='\n')
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, '') for k in COLUMNS})


if __name__ == '__main__':
    main(sys.argv[1])
