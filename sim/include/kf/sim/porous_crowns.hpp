#pragma once
/// @file porous_crowns.hpp
/// Porous tree crowns for the Embree ray caster: each crown (scenes::CrownVolume, a sphere or a cone) is one Embree
/// user geometry whose intersect callback draws the beam's free path inside the volume by Beer-Lambert's law.
/// A ray that enters the crown at t_in and would leave it at t_out travels s = -ln(u) / kappa inside it, with
/// kappa = PAD G(theta) (plant area density [m^2/m^3] times the leaf angle distribution's projection function at the
/// ray's zenith angle theta); if s < t_out - t_in it returns from t_in + s off a leaf whose normal is drawn from the
/// leaf angle distribution, otherwise it passes through to whatever lies behind. This is HELIOS++'s transmittive
/// detailed voxel (3dgeo-heidelberg/helios, src/scene/primitives/DetailedVoxel.cpp,
/// DetailedVoxel::onRayIntersectionTransmittive, l.59-86 at commit 2c0eb4a: kappa = PadBVTotal * G(direction),
/// s = -log(u) / kappa at l.75-76, pass-through when s > the intersection length) applied to a whole crown of
/// uniform density instead of a voxel grid. World frame, metres, z up.
///
/// Why a user geometry and not an intersection filter on the canopy meshes: a filter (Embree's
/// rtcSetGeometryIntersectFilterFunction(3)) accepts or rejects a facet hit at the facet's own distance, the way an
/// alpha-textured leaf is cut out; a return from a depth s inside the crown needs the hit moved off the facet (which
/// filters are not for) or a second ray to find the exit facet. The user geometry gets the whole chord from one
/// analytic sphere or cone intersection, exact for the envelope, and reports the leaf hit at t_in + s directly.
///
/// Determinism: u comes from the counter-based generator keyed by (seed, "lidar_crown", scan, pixel = row * W +
/// column, object id), so a pixel's draws do not depend on thread count, packet order or how often Embree calls the
/// callback for the crown. The callbacks read the key from the CrownRayContext the caller passes to rtcIntersect
/// (its first member is the RTCIntersectContext), and the pixel's lane from the ray's id: every rtcIntersect on a
/// scene with porous crowns must pass a CrownRayContext.

#include <embree3/rtcore.h>

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "kf/core/geometry.hpp"
#include "kf/core/random.hpp"
#include "kf/scenes/crowns.hpp"

namespace kf::sim {

/// What the crown callbacks need to key a ray's draws. Pass &context.context to rtcIntersect (Embree hands that
/// pointer back to the callbacks); set row and column0 before each call: pixel = row * columns + column0 + ray.id.
struct CrownRayContext {
  RTCIntersectContext context;  ///< must stay the first member
  std::uint64_t seed = 0;       ///< scenario seed
  std::uint64_t scan = 0;       ///< scan index
  std::uint32_t columns = 0;    ///< W
  std::uint32_t row = 0;        ///< beam of the packet being traced
  std::uint32_t column0 = 0;    ///< column of the packet's lane 0 (ray id 0)
  /// sub-ray of the beam footprint being traced (LidarConfig::footprint; 0 = the centre ray, the only one without a
  /// footprint): its draws are keyed by pixel + sub_ray * 2^32, so the centre's keys are those without a footprint
  std::uint32_t sub_ray = 0;
};

/// Ross's projection function G(theta) of a leaf angle distribution: the mean projection of unit leaf area onto
/// the plane normal to a direction at zenith angle theta, G(theta) = int_0^{pi/2} g(theta_L) psi(theta, theta_L)
/// dtheta_L with psi the mean of |cos theta cos theta_L + sin theta sin theta_L cos phi| over the leaf azimuth phi
/// (Ross 1981, The Radiation Regime and Architecture of Plant Stands, ch. 2; g from de Wit 1965). Spherical:
/// G = 1/2 exactly; the others are tabulated over theta once and interpolated. G(pi - theta) = G(theta).
class LeafAngleModel {
 public:
  explicit LeafAngleModel(scenes::LeafAngle leaf_angle);
  scenes::LeafAngle leaf_angle() const { return leaf_angle_; }
  /// G at zenith angle @p zenith_rad [rad], any value in [0, pi].
  double G(double zenith_rad) const;
  /// G for a ray direction (world frame, need not be unit).
  double G(const Vec3d& direction) const;
  /// The density g(theta_L) / max g (in [0, 1]), for rejection sampling.
  double relative_density(double inclination_rad) const;

  /// The normal of the leaf a ray of unit direction @p d hits: inclination from g, azimuth uniform, accepted with
  /// probability |n . d| (a leaf is hit in proportion to its projected area), by rejection on three uniforms of
  /// @p rng per try (at most kMaxTries, then the last proposal). Unit, world frame, sign arbitrary.
  Vec3d sample_normal(const Vec3d& d, CounterRng& rng) const;

  static constexpr int kTableSize = 1025;  ///< G samples over theta in [0, pi/2]
  static constexpr int kMaxTries = 64;     ///< rejection tries before the last proposal is taken

 private:
  scenes::LeafAngle leaf_angle_;
  std::array<double, kTableSize> table_{};
};

/// The crowns of one scene as Embree user geometries. Built by RayCaster; immutable afterwards (the callbacks read
/// it from every tracing thread).
class PorousCrowns {
 public:
  PorousCrowns();
  ~PorousCrowns();
  PorousCrowns(const PorousCrowns&) = delete;
  PorousCrowns& operator=(const PorousCrowns&) = delete;

  /// Adds @p volume as a user geometry of @p scene under @p geom_id (= the object's index; object id = geom_id + 1).
  /// Returns false if Embree could not make the geometry (its error handler has the message).
  bool attach(RTCDevice device, RTCScene scene, unsigned geom_id, const scenes::CrownVolume& volume);
  std::size_t size() const { return crowns_.size(); }

  /// One crown: its volume, its leaf angle model and its object id (the key of its draws).
  struct Crown {
    scenes::CrownVolume volume;
    const LeafAngleModel* lad = nullptr;
    std::uint32_t object_id = 0;
  };

  /// Where a ray of origin @p o and direction @p d [m, world] crosses a crown's volume: t_in <= t_out on the ray's
  /// parameter (the same units as d); false if it misses. Exact for the sphere and for the cone closed by its base.
  static bool chord(const scenes::CrownVolume& volume, const Vec3d& o, const Vec3d& d, double& t_in, double& t_out);

  /// The result of a ray against one crown from tnear on: hit (then t and the leaf normal) or passed through.
  struct Crossing {
    bool hit = false;
    double t = 0.0;                   ///< ray parameter of the leaf hit
    Vec3d normal = Vec3d::UnitZ();    ///< leaf normal (world, unit, sign arbitrary)
  };
  /// The crossing of crown @p crown by the ray (o, d) of pixel @p pixel of scan @p scan, from @p tnear on; a leaf
  /// at float(t) >= @p tfar (behind a nearer hit) counts as no hit, and then no leaf normal is drawn. The outcome
  /// for a given key does not depend on tfar otherwise (the free path is the key's first draw).
  static Crossing cross(const Crown& crown, const Vec3d& o, const Vec3d& d, double tnear, double tfar,
                        std::uint64_t seed, std::uint64_t scan, std::uint64_t pixel);

 private:
  std::vector<std::unique_ptr<Crown>> crowns_;                // stable addresses (Embree user pointers)
  std::array<std::unique_ptr<LeafAngleModel>, 3> models_;     // by scenes::LeafAngle, made on first use
};

}  // namespace kf::sim
