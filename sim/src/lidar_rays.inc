// Ray generation of lidar.cpp, included into namespace sse and namespace avx2 after each defines turn_packet (the
// same double products and sums, two or four lanes per operation): one packet's rays, written whole.

void fill_packet(const RayTables& t, std::size_t m, const double* beam, RTCRayHit8& p) {
  std::memcpy(p.ray.org_x, t.origin[0] + m, sizeof p.ray.org_x);
  std::memcpy(p.ray.org_y, t.origin[1] + m, sizeof p.ray.org_y);
  std::memcpy(p.ray.org_z, t.origin[2] + m, sizeof p.ray.org_z);
  turn_packet(t.rotation[0] + m, t.rotation[1] + m, t.rotation[2] + m, beam, p.ray.dir_x);
  turn_packet(t.rotation[3] + m, t.rotation[4] + m, t.rotation[5] + m, beam, p.ray.dir_y);
  turn_packet(t.rotation[6] + m, t.rotation[7] + m, t.rotation[8] + m, beam, p.ray.dir_z);
  // what Embree overwrites on a hit, reset; a miss leaves a stand-in normal, so the kernels need no selects
  for (int k = 0; k < kPacket; ++k) {
    p.ray.tfar[k] = t.t_far;
    p.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
    p.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    p.hit.Ng_x[k] = 0.0f;
    p.hit.Ng_y[k] = 0.0f;
    p.hit.Ng_z[k] = 1.0f;
  }
}
