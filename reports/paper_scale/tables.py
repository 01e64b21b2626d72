#!/usr/bin/python3
"""The paper-scale report's tables and memory plot, from `kfsim run` folders (see README.md).

usage: tables.py RUN_FOLDER [RUN_FOLDER ...]

Per run: the Table 1 analog (ATE 4-DoF, keyframes, keyframe and map bytes, keyframes per submap, ms/scan), the
maps judged on the true scene (metrics map_check: the dense map and the Alg. 3 summaries of 75 and 300 keyframes),
and the process's RSS against the strategies' map bytes over the run (memory.csv, scans.csv map_bytes): its
growth, the part the maps explain, and the rest per scan. Writes RUN/rss_maps.dat and RUN/rss_maps.png (gnuplot).
"""
import csv, json, os, subprocess, sys


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def fmt(v, spec):
    return 'n/a' if v is None else spec % v


def table1(run, m):
    print('### %s: %s, %.0f m driven, %s\n' % (
        os.path.basename(os.path.normpath(run)), m['scenario']['name'], m.get('path_length_m') or 0,
        'vehicle %s' % ('finished' if m['vehicle']['finished'] else 'on route' if not m['vehicle']['off_route']
                        else 'OFF ROUTE')))
    if m['failures']:
        print('FAILURES: ' + '; '.join(m['failures']) + '\n')
    print('| strategy | scans | ATE 4-DoF [m] | keyframes | keyframe MB | map MB | keyframes/submap | lambda_min [1/m^2] | ms/scan |')
    print('|---|---|---|---|---|---|---|---|---|')
    for s in m['strategies']:
        sm = s['metrics']
        print('| %s | %d | %s | %d | %.1f | %.1f | %s | %s | %.1f |' % (
            s['name'], sm['scans'], fmt(sm['ate']['position_yaw_aligned']['rmse_m'] if sm['ate'] else None, '%.3f'),
            sm['keyframes']['count'], sm['keyframes']['bytes'] / 1e6, sm['odometry_map_bytes'] / 1e6,
            fmt(sm['submap_keyframes']['mean'], '%.2f'), fmt(sm['lambda_min_tt_per_correspondence']['mean'], '%.1f'),
            sm['time_ms']['total']['mean']))
    print()


def maps(m):
    rows = []
    for s in m['strategies']:
        c = s['metrics'].get('map_check')
        if not c:
            continue
        for key in ('dense', 'summary_300', 'summary_75'):
            e = c.get(key)
            if e:
                rows.append((s['name'], key, e, c))
    if not rows:
        return
    c = rows[0][3]
    print('Maps on the true scene (voxel %.2f m, %d voxels seen; distances capped at %.0f m; summaries: %s):\n' % (
        c['voxel_m'], c['seen_voxels'], c['max_m'], c['summarizer']))
    print('| strategy | map | keyframes | points | MB | mean distance [m] | p95 [m] | coverage | summary s |')
    print('|---|---|---|---|---|---|---|---|---|')
    for name, key, e, _ in rows:
        print('| %s | %s | %d | %d | %.1f | %.3f | %.3f | %.1f %% | %.3f |' % (
            name, key, e['keyframes'], e['points'], e['bytes'] / 1e6, e['mean_m'], e['p95_m'], 100 * e['coverage'],
            e['seconds']))
    print()


def memory(run, m):
    rss = read_csv(os.path.join(run, 'memory.csv'))
    names = [s['name'] for s in m['strategies']]
    per = {n: {int(r['index']): int(r['map_bytes']) for r in read_csv(os.path.join(run, n, 'scans.csv'))
               if r.get('map_bytes')} for n in names}
    dat = os.path.join(run, 'rss_maps.dat')
    first = None
    with open(dat, 'w') as out:
        out.write('# t_s rss_MB maps_MB\n')
        for r in rss:
            i = int(r['index'])
            t = int(r['stamp_ns']) * 1e-9
            maps_b = sum(per[n].get(i, 0) for n in names)
            rss_b = int(r['rss_bytes'])
            if first is None:
                first = (rss_b, maps_b)
            last = (rss_b, maps_b, t, i)
            out.write('%.2f %.2f %.2f\n' % (t, rss_b / 1e6, maps_b / 1e6))
    growth, map_growth = last[0] - first[0], last[1] - first[1]
    print('Memory (one process, %d strategies): RSS %.0f -> %.0f MB over %d scans; maps %.1f -> %.1f MB; '
          'RSS growth beyond the maps %.1f MB, %.2f kB per scan (%.2f kB per scan and strategy).\n' % (
              len(names), first[0] / 1e6, last[0] / 1e6, last[3] + 1, first[1] / 1e6, last[1] / 1e6,
              (growth - map_growth) / 1e6, (growth - map_growth) / 1e3 / (last[3] + 1),
              (growth - map_growth) / 1e3 / (last[3] + 1) / len(names)))
    png = os.path.join(run, 'rss_maps.png')
    script = ('set terminal pngcairo size 900,500; set output "%s"; set xlabel "time [s]"; set ylabel "MB"; '
              'set key left top; set grid; plot "%s" u 1:2 w l lw 2 t "RSS (process)", '
              '"%s" u 1:3 w l lw 2 t "map bytes (all strategies)", "%s" u 1:($2-$3) w l lw 1 t "RSS - maps"'
              % (png, dat, dat, dat))
    subprocess.run(['gnuplot', '-e', script], check=True)


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    for run in sys.argv[1:]:
        m = json.load(open(os.path.join(run, 'metrics.json')))
        table1(run, m)
        maps(m)
        memory(run, m)


if __name__ == '__main__':
    main()
