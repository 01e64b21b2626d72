#!/usr/bin/python3
"""Small helpers for tools/baselines (Debian's python3-rosbag; run with /usr/bin/python3).

  bag_tools.py extrinsic BAG            T_imu_sensor (x y z qx qy qz qw) from /tf_static's os_sensor -> os_imu
  bag_tools.py rows BAG [TOPIC]         rows (height) of the first cloud on TOPIC (/ouster/points)
  bag_tools.py count BAG TOPIC          number of messages on TOPIC
  bag_tools.py keyframes BAG TOPIC OUT  DLIO's keyframes (geometry_msgs/PoseArray, one message per new keyframe,
                                        stamped with its scan): one stamp a line (s, 9 decimals) into OUT;
                                        prints the count of poses in the last message
  bag_tools.py tf_tum BAG PARENT CHILD OUT [OFFSET_NS]
                                        the /tf transforms PARENT -> CHILD as TUM (one per message; repeated stamps
                                        left out), times minus OFFSET_NS (default 0)
  bag_tools.py time_offset BAG          kfsim.bag_time_offset_ns from /ouster/metadata (kfsim's bag time origin)
  bag_tools.py odom_tum BAG TOPIC OUT OFFSET_NS
                                        a nav_msgs/Odometry (or PoseStamped) topic as TUM, times minus OFFSET_NS (so in
                                        the dataset's simulation time), exact to the ns; leaves out messages stamped 0
                                        (published before the system initialised) and messages whose stamp does not
                                        increase (a repeated pose); prints "kept N zero-stamp Z repeated R"
"""
import sys

import rosbag


def quat_inv_rotate(q, v):
    # rotate v by the inverse of unit quaternion q = (x, y, z, w)
    x, y, z, w = q
    x, y, z = -x, -y, -z
    # v' = v + 2w (u x v) + 2 u x (u x v), u = (x, y, z)
    ux = (y * v[2] - z * v[1], z * v[0] - x * v[2], x * v[1] - y * v[0])
    uux = (y * ux[2] - z * ux[1], z * ux[0] - x * ux[2], x * ux[1] - y * ux[0])
    return tuple(v[i] + 2 * w * ux[i] + 2 * uux[i] for i in range(3))


def extrinsic(bag):
    # /tf_static carries os_sensor -> os_imu, i.e. T_sensor_imu; T_imu_sensor is its inverse
    with rosbag.Bag(bag) as b:
        for _, m, _ in b.read_messages(topics=['/tf_static']):
            for tr in m.transforms:
                if tr.header.frame_id == 'os_sensor' and tr.child_frame_id == 'os_imu':
                    t, r = tr.transform.translation, tr.transform.rotation
                    q = (r.x, r.y, r.z, r.w)
                    ti = quat_inv_rotate(q, (t.x, t.y, t.z))
                    return (-ti[0], -ti[1], -ti[2], -r.x, -r.y, -r.z, r.w)
    raise SystemExit(bag + ': no os_sensor -> os_imu on /tf_static')


def main(argv):
    cmd = argv[1]
    if cmd == 'extrinsic':
        print(' '.join('%.9g' % v for v in extrinsic(argv[2])))
    elif cmd == 'rows':
        topic = argv[3] if len(argv) > 3 else '/ouster/points'
        with rosbag.Bag(argv[2]) as b:
            for _, m, _ in b.read_messages(topics=[topic]):
                print(m.height)
                return
        raise SystemExit(argv[2] + ': no cloud on ' + topic)
    elif cmd == 'count':
        with rosbag.Bag(argv[2]) as b:
            print(b.get_message_count(topic_filters=[argv[3]]))
    elif cmd == 'keyframes':
        stamps, last = [], 0
        with rosbag.Bag(argv[2]) as b:
            for _, m, _ in b.read_messages(topics=[argv[3]]):
                s = m.header.stamp
                if not stamps or (s.secs, s.nsecs) != stamps[-1]:
                    stamps.append((s.secs, s.nsecs))
                last = len(m.poses)
        with open(argv[4], 'w') as f:
            for s in stamps:
                f.write('%d.%09d\n' % s)
        print(last)
    elif cmd == 'tf_tum':
        parent, child = argv[3], argv[4]
        offset = int(argv[6]) if len(argv) > 6 else 0
        with rosbag.Bag(argv[2]) as b, open(argv[5], 'w') as f:
            prev = None
            for _, m, _ in b.read_messages(topics=['/tf']):
                for tr in m.transforms:
                    if tr.header.frame_id != parent or tr.child_frame_id != child:
                        continue
                    s = (tr.header.stamp.secs, tr.header.stamp.nsecs)
                    if prev is not None and s <= prev:
                        continue
                    prev = s
                    t, r = tr.transform.translation, tr.transform.rotation
                    ns = s[0] * 1000000000 + s[1] - offset
                    f.write('%s%d.%09d %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n' % (
                        '-' if ns < 0 else '', abs(ns) // 1000000000, abs(ns) % 1000000000,
                        t.x, t.y, t.z, r.x, r.y, r.z, r.w))
    elif cmd == 'time_offset':
        import json
        with rosbag.Bag(argv[2]) as b:
            for _, m, _ in b.read_messages(topics=['/ouster/metadata']):
                print(json.loads(m.data)['kfsim']['bag_time_offset_ns'])
                return
        raise SystemExit(argv[2] + ': no /ouster/metadata')
    elif cmd == 'odom_tum':
        offset = int(argv[5])
        kept = zero = repeated = 0
        prev = None
        with rosbag.Bag(argv[2]) as b, open(argv[4], 'w') as f:
            for _, m, _ in b.read_messages(topics=[argv[3]]):
                ns = m.header.stamp.secs * 1000000000 + m.header.stamp.nsecs
                if ns == 0:
                    zero += 1
                    continue
                if prev is not None and ns <= prev:
                    repeated += 1
                    continue
                prev = ns
                p = m.pose.pose if hasattr(m.pose, 'pose') else m.pose
                t = ns - offset
                sign = '-' if t < 0 else ''
                f.write('%s%d.%09d %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n' % (
                    sign, abs(t) // 1000000000, abs(t) % 1000000000, p.position.x, p.position.y, p.position.z,
                    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w))
                kept += 1
        print('kept %d zero-stamp %d repeated %d' % (kept, zero, repeated))
    else:
        raise SystemExit(__doc__)


if __name__ == '__main__':
    main(sys.argv)
