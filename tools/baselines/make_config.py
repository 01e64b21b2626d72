#!/usr/bin/python3
"""Writes a system's launch file and parameter file for a kfsim bag: the stock ones with only the topics, the
extrinsics (and FAST-LIO2's scan_line and pcd_save_en) changed. Prints what it changed.

  make_config.py dlio    WS_SRC OUTDIR x y z qx qy qz qw ROWS
  make_config.py fastlio WS_SRC OUTDIR x y z qx qy qz qw ROWS
(x y z qx qy qz qw: T_imu_sensor, the sensor (os_sensor, the clouds' frame) in the IMU = base frame.)
"""
import os
import re
import sys


def rot(qx, qy, qz, qw):
    return [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw),
            2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw),
            2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)]


def fmt(v):
    return '[ ' + ', '.join('%.9g' % (x + 0.0) for x in v) + ' ]'


def sub1(pattern, repl, text, what):
    new, n = re.subn(pattern, repl, text, count=1, flags=re.M | re.S)
    if n != 1:
        raise SystemExit('make_config.py: cannot find ' + what)
    return new


def main(a):
    system, src, out = a[1], a[2], a[3]
    x, y, z, qx, qy, qz, qw = map(float, a[4:11])
    rows = int(a[11])
    R = rot(qx, qy, qz, qw)
    os.makedirs(out, exist_ok=True)
    changes = []
    if system == 'dlio':
        pkg = os.path.join(src, 'direct_lidar_inertial_odometry')
        text = open(os.path.join(pkg, 'cfg/dlio.yaml')).read()
        # baselink2imu: identity (our IMU is the base); baselink2lidar: the clouds' frame in the base frame
        text = sub1(r'(baselink2imu:\s*\n\s*t: )\[[^\]]*\](\s*\n\s*R: )\[[^\]]*\]',
                    r'\g<1>' + fmt([0, 0, 0]) + r'\g<2>' + fmt([1, 0, 0, 0, 1, 0, 0, 0, 1]), text, 'baselink2imu')
        text = sub1(r'(baselink2lidar:\s*\n\s*t: )\[[^\]]*\](\s*\n\s*R: )\[[^\]]*\]',
                    r'\g<1>' + fmt([x, y, z]) + r'\g<2>' + fmt(R), text, 'baselink2lidar')
        open(os.path.join(out, 'dlio.yaml'), 'w').write(text)
        changes += ['cfg/dlio.yaml extrinsics/baselink2imu: t [0 0 0], R identity',
                    'cfg/dlio.yaml extrinsics/baselink2lidar: t %s, R %s' % (fmt([x, y, z]), fmt(R))]
        launch = open(os.path.join(pkg, 'launch/dlio.launch')).read()
        launch = launch.replace('$(find direct_lidar_inertial_odometry)/cfg/dlio.yaml',
                                os.path.join(os.path.abspath(out), 'dlio.yaml'))
        launch = sub1(r'(<arg name="pointcloud_topic" default=")[^"]*"', r'\g<1>/ouster/points"', launch, 'pointcloud_topic')
        launch = sub1(r'(<arg name="imu_topic" default=")[^"]*"', r'\g<1>/ouster/imu"', launch, 'imu_topic')
        open(os.path.join(out, 'dlio.launch'), 'w').write(launch)
        changes += ['launch/dlio.launch: pointcloud_topic /ouster/points, imu_topic /ouster/imu, '
                    'dlio.yaml from this folder (cfg/params.yaml stock: calibration 3 s, keyframe 1 m / 45 deg)']
    elif system == 'fastlio':
        pkg = os.path.join(src, 'FAST_LIO')
        text = open(os.path.join(pkg, 'config/ouster64.yaml')).read()
        text = sub1(r'(lid_topic:\s*)"[^"]*"', r'\g<1>"/ouster/points"', text, 'lid_topic')
        text = sub1(r'(imu_topic:\s*)"[^"]*"', r'\g<1>"/ouster/imu"', text, 'imu_topic')
        text = sub1(r'(scan_line:\s*)\d+', r'\g<1>%d' % rows, text, 'scan_line')
        text = sub1(r'(extrinsic_T:\s*)\[[^\]]*\]', r'\g<1>' + fmt([x, y, z]), text, 'extrinsic_T')
        text = sub1(r'(extrinsic_R:\s*)\[[^\]]*\]', r'\g<1>' + fmt(R), text, 'extrinsic_R')
        keep_pcd_save = os.environ.get('FASTLIO_PCD_SAVE') == '1'  # stock pcd_save_en: true, to measure its memory
        if not keep_pcd_save:
            text = sub1(r'(pcd_save_en:\s*)true', r'\g<1>false', text, 'pcd_save_en')
        open(os.path.join(out, 'ouster64.yaml'), 'w').write(text)
        changes += ['config/ouster64.yaml common/lid_topic /ouster/points, common/imu_topic /ouster/imu',
                    'config/ouster64.yaml preprocess/scan_line %d (lidar_type 3 Ouster, blind 4, timestamp_unit 3 stock)' % rows,
                    'config/ouster64.yaml mapping/extrinsic_T %s, extrinsic_R %s' % (fmt([x, y, z]), fmt(R)),
                    'config/ouster64.yaml pcd_save/pcd_save_en stock true (FASTLIO_PCD_SAVE=1)' if keep_pcd_save else
                    'config/ouster64.yaml pcd_save/pcd_save_en false (stock true keeps every scan in memory)']
        launch = open(os.path.join(pkg, 'launch/mapping_ouster64.launch')).read()
        launch = launch.replace('$(find fast_lio)/config/ouster64.yaml', os.path.join(os.path.abspath(out), 'ouster64.yaml'))
        launch = sub1(r'(<arg name="rviz" default=")true"', r'\g<1>false"', launch, 'rviz')
        open(os.path.join(out, 'fastlio.launch'), 'w').write(launch)
        changes += ['launch/mapping_ouster64.launch: rviz false, ouster64.yaml from this folder (its other params stock)']
    else:
        raise SystemExit(__doc__)
    open(os.path.join(out, 'changes.txt'), 'w').write('\n'.join(changes) + '\n')
    print('\n'.join(changes))


if __name__ == '__main__':
    main(sys.argv)
