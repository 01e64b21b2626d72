// The per-pixel sensor model of lidar.cpp, over kLanes lanes of GCC vectors. Included twice by lidar.cpp, into
// namespace sse (4 lanes, baseline x86-64) and namespace avx2 (8 lanes, #pragma GCC target("avx2")); each namespace
// first defines kLanes, the vector types vf / vi / vu and the helpers that differ by instruction set (vsqrt, any,
// gather_pairs, gather_rows, split_words, store_pixels). Comparisons give all-ones (true) or zero lanes.

template <class V, class T>
[[gnu::always_inline]] inline V load(const T* p) {
  static_assert(sizeof(V) == kLanes * sizeof(T));
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
[[gnu::always_inline]] inline vf splat(float x) { return vf{} + x; }
[[gnu::always_inline]] inline vf to_float(vi x) { return __builtin_convertvector(x, vf); }
[[gnu::always_inline]] inline vi to_int(vf x) { return __builtin_convertvector(x, vi); }  // truncates
[[gnu::always_inline]] inline vf vmax(vf a, vf b) { return a > b ? a : b; }
[[gnu::always_inline]] inline vf vmin(vf a, vf b) { return a < b ? a : b; }

/// The sensor model for kLanes lanes of one traced packet (row i, lanes l0 .. l0 + kLanes - 1 = columns m0 + l0 ...;
/// the first count of them are pixels): the points Ouster's driver would report and their truth. In float (the
/// output is float and 1 mm quantised); only the table lookups and the rare ziggurat rejection run lane by lane.
[[gnu::always_inline]] inline void shade_lanes(const ShadeContext& ctx, const RTCRayHit8& packet, int i, int m0, int l0,
                                               int count, const std::uint64_t* words, LidarPoint* points,
                                               PointTruth* truth) {
  const float n = ctx.n;
  const vf zero = splat(0.0f), one = splat(1.0f);

  // hits; object ids (the invalid id + 1 wraps to 0, the miss entry)
  const vi geom = load<vi>(packet.hit.geomID + l0);
  const vi hit = geom != static_cast<std::int32_t>(RTC_INVALID_GEOMETRY_ID);
  const vi id = geom + 1;
  const vf dz = load<vf>(packet.ray.dir_z + l0);
  const vi t_ns = load<vi>(ctx.column_t_ns + m0 + l0);

  // no lane hit anything (the sky): no returns and no truth, the sky's near-IR ambient only; the same words the
  // general path below writes for misses
  if (!any(hit)) {
    const vf ambient = static_cast<float>(kAmbientSky) * vmax(zero, dz);
    const vi ambient_u16 = to_int(vmin(vmax(ambient, zero), splat(65535.0f)) + 0.5f);
    const vf point[8] = {zero, zero, zero, zero, reinterpret_cast<vf>(t_ns), reinterpret_cast<vf>(vi{} | (i << 16)),
                         reinterpret_cast<vf>(ambient_u16 & 0xffff), zero};
    const vf truth_front[4] = {zero, zero, zero, zero};
    store_pixels(point, truth_front, vi{}, vi{}, count, points, truth);
    return;
  }

  alignas(32) std::uint32_t ids[kLanes];
  std::memcpy(ids, &id, sizeof ids);

  // per object: range90, signal scale, ambient scale, reflectivity
  vf object[4];
  gather_rows(ctx.object, ids, object);
  const vf range90 = object[0], signal_scale = object[1], ambient_scale = object[2], reflectivity = object[3];

  // the pixels' random words (low 32 bits: dropout, high 32 bits: range noise), a column's kRowsPerBlock apart
  vu low, high;
  split_words(words, kRowsPerBlock, low, high);

  // Embree's geometric normal, normalised and facing the ray (a miss keeps the stand-in set before tracing)
  const vf gx = load<vf>(packet.hit.Ng_x + l0), gy = load<vf>(packet.hit.Ng_y + l0), gz = load<vf>(packet.hit.Ng_z + l0);
  const vf dx = load<vf>(packet.ray.dir_x + l0), dy = load<vf>(packet.ray.dir_y + l0);
  const vf inv_norm = one / vsqrt(gx * gx + gy * gy + gz * gz);
  const vf dot = (gx * dx + gy * dy + gz * dz) * inv_norm;
  const vf facing = dot > 0.0f ? -inv_norm : inv_norm;
  const vf nx = gx * facing, ny = gy * facing, nz = gz * facing;
  const vf cos_incidence = vmax(dot < 0.0f ? -dot : dot, splat(static_cast<float>(kMinCos)));

  // noiseless range from the lidar origin (a miss keeps tfar = max range, harmless: misses report nothing)
  const vf t_hit = load<vf>(packet.ray.tfar + l0);
  const vf true_range = t_hit + n;

  // detection: logistic in the normalised range u = R / (R90(rho) sqrt(cos a)), tabulated on [0, 4) and
  // interpolated, 0 beyond; against a uniform from the top 24 bits of the word's low half
  const vf u = true_range / (range90 * vsqrt(cos_incidence));
  constexpr float kBinsPerUnit = DetectionTable::kBins / DetectionTable::kEnd;
  const vf g = vmin(vmax(u, zero), splat(static_cast<float>(DetectionTable::kEnd))) * kBinsPerUnit;
  const vi bin = to_int(g);
  const vi j = bin < DetectionTable::kBins - 1 ? bin : vi{} + (DetectionTable::kBins - 1);
  alignas(32) std::int32_t bins[kLanes];
  std::memcpy(bins, &j, sizeof bins);
  vf p_lo, p_hi;
  gather_pairs(kDetectionTable.pf, bins, p_lo, p_hi);
  const vf w = g - to_float(j);
  vf p = u < static_cast<float>(DetectionTable::kEnd) ? (one - w) * p_lo + w * p_hi : zero;

  // the datasheet model instead (lidar.hpp): each hit's SNR, its detection probability and repeatability, lane by
  // lane in double with the functions the public ones call (so identical for either kernel and any thread count)
  vf sigma_datasheet = zero;
  if (ctx.datasheet) {
    p = zero;
    for (int k = 0; k < count; ++k)
      if (hit[k]) {
        const double snr = snr_of(ctx.object_snr[ids[k]], static_cast<double>(true_range[k]),
                                  static_cast<double>(cos_incidence[k]));
        p[k] = static_cast<float>(detection_of_snr(ctx.snr_slope, snr));
        sigma_datasheet[k] = static_cast<float>(sigma_of_snr(snr));
      }
  }
  const vf uniform = to_float(reinterpret_cast<vi>(low >> 8)) * 0x1.0p-24f;
  const vi detected = (uniform < p) | (ctx.dropouts ? vi{} : vi{} - 1);
  vi returned = hit & (true_range >= ctx.min_range) & detected;
  // a glass pane that kept the beam without returning it (the filter let the hit stand: glass_outcome lost it)
  if (ctx.glass != nullptr)
    for (int k = 0; k < count; ++k)
      if (hit[k] && ctx.glass[ids[k]] != nullptr &&
          glass_outcome(*ctx.glass[ids[k]], gx[k], gy[k], gz[k], dx[k], dy[k], dz[k], ctx.seed, ctx.scan,
                        std::uint64_t{static_cast<std::uint32_t>(i)} * ctx.columns +
                            static_cast<std::uint64_t>(m0 + l0 + k)) == GlassOutcome::kLost)
        returned[k] = 0;

  // range noise: the ziggurat's fast path on the word's high half (layer bits 0-7, sign bit 8, position 9-31)
  const vi layer = reinterpret_cast<vi>(high & 0xff);
  alignas(32) std::int32_t layers[kLanes];
  std::memcpy(layers, &layer, sizeof layers);
  vf edge, next_edge;
  gather_pairs(kZiggurat.xf, layers, edge, next_edge);
  const vf x = to_float(reinterpret_cast<vi>(high >> 9)) * 0x1.0p-23f * edge;
  vf noise = (high & 0x100) != 0 ? -x : x;
  const vi accepted = x < next_edge;

  // the ziggurat's slow path, for the ~1% of draws outside their layer's rectangle
  const vi slow = returned & ~accepted;
  if (ctx.noise && any(slow))
    for (int k = 0; k < count; ++k)
      if (slow[k]) {
        CounterRng more(ctx.seed, kStreamPixel, ctx.scan, static_cast<std::uint64_t>(m0 + l0 + k),
                        ctx.extra_key + static_cast<std::uint64_t>(i));
        noise[k] = static_cast<float>(gaussian(high[k], more));
      }

  // measured range, 1 mm quantisation of round(1000 t + n) [mm] (truncating x + 0.5 rounds half up; negative
  // values end up at the 1 mm floor either way); sigma grows with u^2 up to sigma_max
  const vf sigma = ctx.datasheet ? sigma_datasheet : ctx.sigma_min + ctx.sigma_span * vmin(u * u, one);
  const vf t_measured = ctx.noise ? t_hit + sigma * noise : t_hit;
  const vi mm = to_int(1000.0f * t_measured + (1000.0f * n + 0.5f));
  const vi range_mm = mm > 1 ? mm : vi{} + 1;
  // the datasheet model's min range holds for the measured range too: the firmware drops what it measures closer
  if (ctx.datasheet) returned &= range_mm >= ctx.min_range_mm;

  // xyz as Ouster computes it from the range: (r - n) d + n [cos theta_e, sin theta_e, 0], in the sensor frame
  const vf r = 1e-3f * to_float(range_mm) - n;
  const float b0 = ctx.beam_direction[0], b1 = ctx.beam_direction[1], b2 = ctx.beam_direction[2];
  vf xyz[3];
  for (int a = 0; a < 3; ++a) {
    const auto row = static_cast<size_t>(3 * a);
    const vf d = load<vf>(ctx.column_rotation[row] + m0 + l0) * b0 + load<vf>(ctx.column_rotation[row + 1] + m0 + l0) * b1 +
                 load<vf>(ctx.column_rotation[row + 2] + m0 + l0) * b2;
    xyz[a] = returned ? r * d + load<vf>(ctx.column_origin[a] + m0 + l0) : zero;
  }

  // signal photons ~ rho cos a / R^2; near-IR ambient: sunlight on the surface, or the sky's
  const vf range_m = vmax(true_range, splat(0.1f));
  const vf intensity = returned ? signal_scale * cos_incidence / (range_m * range_m) : zero;
  const vf ambient = hit ? ambient_scale * (0.2f + 0.8f * vmax(zero, nz)) : static_cast<float>(kAmbientSky) * vmax(zero, dz);
  const vi ambient_u16 = to_int(vmin(vmax(ambient, zero), splat(65535.0f)) + 0.5f);

  // the outputs: LidarPoint as 8 words (x y z intensity t, reflectivity + ring << 16, ambient + zero padding, range
  // [mm]), PointTruth as 6 (noiseless range, normal xyz, object id, primitive id), zero where there is none
  const vf point[8] = {xyz[0],
                       xyz[1],
                       xyz[2],
                       intensity,
                       reinterpret_cast<vf>(t_ns),
                       reinterpret_cast<vf>((returned & to_int(reflectivity)) | (i << 16)),
                       reinterpret_cast<vf>(ambient_u16 & 0xffff),
                       reinterpret_cast<vf>(returned & range_mm)};
  const vf truth_front[4] = {hit ? true_range : zero, hit ? nx : zero, hit ? ny : zero, hit ? nz : zero};
  store_pixels(point, truth_front, id, hit & load<vi>(packet.hit.primID + l0), count, points, truth);
}

/// The sensor model for the pixels of one traced packet (row i, columns m0 .. m0 + count - 1), kLanes at a time.
void shade_packet(const ShadeContext& ctx, const RTCRayHit8& packet, int i, int m0, int count,
                  const std::uint64_t* words, LidarPoint* points, PointTruth* truth) {
  for (int l0 = 0; l0 < count; l0 += kLanes)
    shade_lanes(ctx, packet, i, m0, l0, std::min(kLanes, count - l0), words + l0 * kRowsPerBlock, points + l0,
                truth + l0);
}
