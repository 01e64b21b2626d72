// The learned descriptor's network, inference and training in libtorch (the only file that includes torch
// headers; built with KF_WITH_TORCH). Layout after OverlapTransformer (Ma et al. 2022), read in the authors'
// haomo-ai/OverlapTransformer, modules/overlap_transformer.py: featureExtracter's k x 1 convolutions conv1..conv11
// (lines 27-47: 5x1, then 3x1 with stride (2, 1), ReLU, their batch norms unused in forward), one
// nn.TransformerEncoderLayer without positional encoding (lines 55-56), and forward's concatenation of the
// convolution and transformer features, 1x1 convLast2, F.normalize and NetVLADLoupe (modules/netvlad.py).
// Slimmed for one CPU core: five convolutions instead of eleven (the fifth spans the remaining height),
// d_model 64 instead of 256, 16 NetVLAD clusters instead of 64 and no context gating. Their loss
// (modules/loss.py, triplet_loss, line 17: margin + d(q, p) - d(q, n), clamped, lazy = max over negatives)
// becomes here a graded in-batch triplet loss, since the simulator labels every pair with its true overlap.
#include "kf/core/learned_descriptor.hpp"

#include <dlfcn.h>
#include <torch/torch.h>

#include <cstring>
#include <filesystem>
#include <mutex>
#include <stdexcept>

namespace kf {

namespace {

constexpr std::int64_t kFormatVersion = 2;  // 1: pixels held range / max_range (not loadable now)
namespace F = torch::nn::functional;

// the network: see the file comment of learned_descriptor.hpp
struct NetImpl : torch::nn::Module {
  NetImpl(const LearnedNetConfig& c, int rows) {
    // height-collapsing convolutions: k x 1 kernels, so every column is processed alone
    int h = rows;
    auto conv = [&h](int in, int out, int k, int stride) {
      h = (h - k) / stride + 1;
      return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, {k, 1}).stride({stride, 1}));
    };
    conv1 = register_module("conv1", conv(1, c.conv1, 5, 1));
    conv2 = register_module("conv2", conv(c.conv1, c.conv2, 3, 2));
    conv3 = register_module("conv3", conv(c.conv2, c.conv3, 3, 2));
    conv4 = register_module("conv4", conv(c.conv3, c.conv4, 3, 2));
    if (h < 1) throw std::invalid_argument("learned descriptor: " + std::to_string(rows) + " rows are too few");
    conv5 = register_module("conv5", torch::nn::Conv2d(torch::nn::Conv2dOptions(c.conv4, c.d_model, {h, 1})));
    // one transformer encoder layer, no positional encoding (permutation-equivariant over the columns)
    transformer = register_module(
        "transformer", torch::nn::TransformerEncoderLayer(
                           torch::nn::TransformerEncoderLayerOptions(c.d_model, c.heads).dim_feedforward(c.feedforward).dropout(0.0)));
    merge = register_module("merge", torch::nn::Conv1d(torch::nn::Conv1dOptions(2 * c.d_model, c.d_model, 1)));
    // NetVLAD: soft assignment to K clusters and their centres
    assign = register_module("assign", torch::nn::Conv1d(torch::nn::Conv1dOptions(c.d_model, c.clusters, 1)));
    centers = register_parameter("centers", torch::randn({c.clusters, c.d_model}) / std::sqrt(double(c.d_model)));
    project = register_module("project", torch::nn::Linear(c.clusters * c.d_model, c.dimension));
  }

  /// @param x  (B, 1, R, W) range images; returns (B, dimension) unit descriptors
  torch::Tensor forward(torch::Tensor x) {
    x = torch::relu(conv1(x));
    x = torch::relu(conv2(x));
    x = torch::relu(conv3(x));
    x = torch::relu(conv4(x));
    x = torch::relu(conv5(x)).squeeze(2);  // (B, d, W): one token per column
    // self-attention across the columns; the layer wants (sequence, batch, feature)
    const torch::Tensor t = transformer(x.permute({2, 0, 1})).permute({1, 2, 0});
    torch::Tensor f = merge(torch::cat({x, t}, 1));
    f = F::normalize(f, F::NormalizeFuncOptions().dim(1));
    // NetVLAD: residuals to the centres, summed over the columns with the soft assignment as weights
    const torch::Tensor a = torch::softmax(assign(f), 1);                                  // (B, K, W)
    torch::Tensor vlad = torch::bmm(a, f.transpose(1, 2)) - a.sum(2).unsqueeze(2) * centers.unsqueeze(0);  // (B, K, d)
    vlad = F::normalize(vlad, F::NormalizeFuncOptions().dim(2)).flatten(1);
    vlad = F::normalize(vlad, F::NormalizeFuncOptions().dim(1));
    return F::normalize(project(vlad), F::NormalizeFuncOptions().dim(1));
  }

  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr}, conv3{nullptr}, conv4{nullptr}, conv5{nullptr};
  torch::nn::TransformerEncoderLayer transformer{nullptr};
  torch::nn::Conv1d merge{nullptr}, assign{nullptr};
  torch::Tensor centers;
  torch::nn::Linear project{nullptr};
};
TORCH_MODULE(Net);

// LearnedNetConfig <-> a list of ints, in fields() order
struct IntCollector {
  std::vector<int*> values;
  template <class T> void num(const char*, T& v, double, double, const char*) { values.push_back(&v); }
};
std::vector<int*> net_values(LearnedNetConfig& c) {
  IntCollector collector;
  c.fields(collector);
  return collector.values;
}

// the first line of a libtorch error (the rest is a C++ backtrace)
std::string first_line(const char* what) {
  const std::string s = what;
  return s.substr(0, s.find('\n'));
}

torch::Tensor batch_of(const std::vector<std::vector<float>>& images, const RangeImageGeometry& g) {
  const std::int64_t n = static_cast<std::int64_t>(g.rows) * g.columns;
  torch::Tensor x = torch::empty({static_cast<std::int64_t>(images.size()), 1, g.rows, g.columns});
  for (std::size_t i = 0; i < images.size(); ++i) {
    if (static_cast<std::int64_t>(images[i].size()) != n)
      throw std::invalid_argument("learned descriptor: range image of " + std::to_string(images[i].size()) +
                                  " pixels, expected " + std::to_string(n));
    std::memcpy(x[static_cast<std::int64_t>(i)].data_ptr<float>(), images[i].data(), n * sizeof(float));
  }
  return x;
}

std::vector<std::vector<float>> rows_of(const torch::Tensor& e) {
  const torch::Tensor c = e.contiguous();
  std::vector<std::vector<float>> out(static_cast<std::size_t>(c.size(0)));
  for (std::int64_t i = 0; i < c.size(0); ++i) {
    const float* p = c[i].data_ptr<float>();
    out[static_cast<std::size_t>(i)].assign(p, p + c.size(1));
  }
  return out;
}

}  // namespace

bool learned_descriptor_available() { return true; }

std::string learned_blas_info() {
  // libtorch calls the BLAS behind libblas.so.3 (Debian's alternative); OpenBLAS says so itself
  void* f = dlsym(RTLD_DEFAULT, "openblas_get_config");
  if (f == nullptr) return "reference BLAS (no openblas_get_config)";
  using GetConfig = char* (*)();
  GetConfig get_config;
  std::memcpy(&get_config, &f, sizeof(f));
  return std::string("OpenBLAS ") + get_config();
}

void set_learned_threads(int threads) {
  static std::once_flag once;
  std::call_once(once, [threads] {
    const int n = std::max(threads, 1);
    torch::set_num_threads(n);  // intra-op (OpenMP)
    try {
      torch::set_num_interop_threads(n);  // allowed once, before any inter-op work
    } catch (const c10::Error&) {
    }
    // OpenBLAS keeps its own pool (the pthread build Debian installs as libblas.so.3)
    if (void* f = dlsym(RTLD_DEFAULT, "openblas_set_num_threads")) {
      using SetThreads = void (*)(int);
      SetThreads set;
      std::memcpy(&set, &f, sizeof(f));
      set(n);
    }
  });
}

// ---------------------------------------------------------------------------------------------------------------
// inference

struct LearnedDescriptor::Impl {
  Net net{nullptr};
};

LearnedDescriptor::LearnedDescriptor(const DescriptorConfig& config) : geometry_(range_geometry(config)) {
  set_learned_threads(1);
  const std::string path = config.weights.empty() ? default_learned_weights_path() : config.weights;
  const std::string where = "descriptor.weights: " + path;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw std::invalid_argument(where + ": no such file (expected a weights file written by kfsim train-descriptor)");
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path);
  } catch (const c10::Error& e) {
    throw std::invalid_argument(where + ": not a weights archive written by kfsim train-descriptor (libtorch: " +
                                first_line(e.what()) + ")");
  }
  // the header entries, each checked against what this build and config expect
  auto entry = [&](const char* key, std::int64_t count, torch::ScalarType type) {
    torch::Tensor t;
    if (!archive.try_read(key, t) || t.dim() != 1 || t.size(0) != count || t.scalar_type() != type)
      throw std::invalid_argument(where + ": entry '" + key + "' missing or malformed (expected " +
                                  std::to_string(count) + " values; not a kfsim train-descriptor file?)");
    return t;
  };
  const std::int64_t format = entry("format", 1, torch::kInt64).item<std::int64_t>();
  if (format != kFormatVersion)
    throw std::invalid_argument(where + ": format version " + std::to_string(format) + ", expected " +
                                std::to_string(kFormatVersion));
  const torch::Tensor input = entry("input", 2, torch::kInt64);
  const std::int64_t rows = input[0].item<std::int64_t>(), columns = input[1].item<std::int64_t>();
  if (rows != geometry_.rows || columns != geometry_.columns)
    throw std::invalid_argument(where + ": weights for a " + std::to_string(rows) + " x " + std::to_string(columns) +
                                " range image, but descriptor.rows x descriptor.columns is " +
                                std::to_string(geometry_.rows) + " x " + std::to_string(geometry_.columns));
  const torch::Tensor geometry = entry("geometry", 3, torch::kFloat64);
  geometry_.elevation_min_deg = geometry[0].item<double>();
  geometry_.elevation_max_deg = geometry[1].item<double>();
  geometry_.max_range_m = geometry[2].item<double>();
  const std::vector<int*> values = net_values(net_);
  const torch::Tensor net = entry("net", static_cast<std::int64_t>(values.size()), torch::kInt64);
  for (std::size_t i = 0; i < values.size(); ++i) *values[i] = static_cast<int>(net[static_cast<std::int64_t>(i)].item<std::int64_t>());
  if (net_.dimension != PolarHistogramDescriptor::kDimension)
    throw std::invalid_argument(where + ": descriptor length " + std::to_string(net_.dimension) + ", expected " +
                                std::to_string(PolarHistogramDescriptor::kDimension));
  // the module: every parameter by name and shape
  impl_ = std::make_unique<Impl>();
  try {
    impl_->net = Net(net_, geometry_.rows);
    torch::serialize::InputArchive module;
    archive.read("module", module);
    impl_->net->load(module);
  } catch (const c10::Error& e) {
    throw std::invalid_argument(where + ": module parameters do not fit the network the file describes (libtorch: " +
                                first_line(e.what()) + ")");
  }
  impl_->net->eval();
}

LearnedDescriptor::~LearnedDescriptor() = default;

int LearnedDescriptor::dimension() const { return net_.dimension; }

std::vector<float> LearnedDescriptor::compute(std::span<const Vec3d> points_sensor) const {
  return compute_image(range_image(points_sensor, geometry_));
}

std::vector<float> LearnedDescriptor::compute_image(std::span<const float> image) const {
  if (image.size() != static_cast<std::size_t>(geometry_.rows) * static_cast<std::size_t>(geometry_.columns))
    throw std::invalid_argument("learned descriptor: range image of " + std::to_string(image.size()) +
                                " pixels, expected " + std::to_string(geometry_.rows * geometry_.columns));
  c10::InferenceMode inference;
  const torch::Tensor x =
      torch::from_blob(const_cast<float*>(image.data()), {1, 1, geometry_.rows, geometry_.columns}, torch::kFloat32);
  const torch::Tensor e = impl_->net->forward(x).contiguous();
  const float* p = e.data_ptr<float>();
  return std::vector<float>(p, p + e.size(1));
}

// ---------------------------------------------------------------------------------------------------------------
// training

struct LearnedTrainer::Impl {
  LearnedNetConfig net_config;
  RangeImageGeometry geometry;
  LearnedTrainerOptions options;
  Net net{nullptr};
  std::unique_ptr<torch::optim::Adam> adam;

  // the loss of a batch (see the class comment)
  std::pair<torch::Tensor, LearnedStepLoss> loss(const std::vector<std::vector<float>>& images,
                                                 const std::vector<float>& overlap) {
    const std::int64_t B = static_cast<std::int64_t>(images.size());
    if (static_cast<std::int64_t>(overlap.size()) != B * B)
      throw std::invalid_argument("learned trainer: overlap matrix of " + std::to_string(overlap.size()) +
                                  " values for a batch of " + std::to_string(B));
    const torch::Tensor e = net->forward(batch_of(images, geometry));
    const torch::Tensor d = (e.unsqueeze(1) - e.unsqueeze(0)).pow(2).sum(2).clamp_min(1e-12).sqrt();  // (B, B)
    const torch::Tensor j = torch::from_blob(const_cast<float*>(overlap.data()), {B, B}, torch::kFloat32).clone();
    const torch::Tensor off_diagonal = 1.0 - torch::eye(B);
    // graded triplets (i, j, k): J(i, j) >= J(i, k) + gap, j and k both not i
    const torch::Tensor gap = j.unsqueeze(2) - j.unsqueeze(1);  // [i][j][k] = J(i, j) - J(i, k)
    const torch::Tensor valid = (gap >= options.min_overlap_gap).to(torch::kFloat32) * off_diagonal.unsqueeze(2) *
                                off_diagonal.unsqueeze(1);
    const torch::Tensor hinge = torch::relu(d.unsqueeze(2) - d.unsqueeze(1) + options.margin * gap);
    const torch::Tensor count = valid.sum();
    const torch::Tensor ranking = (hinge * valid).sum() / count.clamp_min(1.0);
    // calibration: pairs with overlap in the band sit at alpha_target
    const torch::Tensor band =
        (j >= options.calib_low).to(torch::kFloat32) * (j <= options.calib_high).to(torch::kFloat32) * off_diagonal;
    const torch::Tensor calibration = ((d - options.alpha_target).pow(2) * band).sum() / band.sum().clamp_min(1.0);
    const torch::Tensor total = ranking + options.calib_weight * calibration;
    LearnedStepLoss out;
    out.total = total.item<double>();
    out.ranking = ranking.item<double>();
    out.calibration = calibration.item<double>();
    out.triples = static_cast<int>(count.item<double>());
    return {total, out};
  }
};

LearnedTrainer::LearnedTrainer(const LearnedNetConfig& net, const RangeImageGeometry& geometry,
                               const LearnedTrainerOptions& options)
    : impl_(std::make_unique<Impl>()) {
  set_learned_threads(1);
  if (net.d_model % net.heads != 0)
    throw std::invalid_argument("net.d_model: " + std::to_string(net.d_model) + " is not a multiple of net.heads (" +
                                std::to_string(net.heads) + ")");
  impl_->net_config = net;
  impl_->geometry = geometry;
  impl_->options = options;
  torch::manual_seed(options.seed);
  impl_->net = Net(net, geometry.rows);
  impl_->adam = std::make_unique<torch::optim::Adam>(
      impl_->net->parameters(), torch::optim::AdamOptions(options.learning_rate).weight_decay(options.weight_decay));
}

LearnedTrainer::~LearnedTrainer() = default;

LearnedStepLoss LearnedTrainer::step(const std::vector<std::vector<float>>& images, const std::vector<float>& overlap) {
  impl_->net->train();
  impl_->adam->zero_grad();
  auto [total, out] = impl_->loss(images, overlap);
  total.backward();
  impl_->adam->step();
  return out;
}

LearnedStepLoss LearnedTrainer::evaluate(const std::vector<std::vector<float>>& images,
                                         const std::vector<float>& overlap) {
  impl_->net->eval();
  torch::NoGradGuard no_grad;
  return impl_->loss(images, overlap).second;
}

std::vector<std::vector<float>> LearnedTrainer::embed(const std::vector<std::vector<float>>& images) {
  impl_->net->eval();
  torch::NoGradGuard no_grad;
  std::vector<std::vector<float>> out;
  // in chunks, so memory stays small
  constexpr std::size_t kChunk = 32;
  for (std::size_t i = 0; i < images.size(); i += kChunk) {
    const std::vector<std::vector<float>> part(images.begin() + static_cast<std::ptrdiff_t>(i),
                                               images.begin() + static_cast<std::ptrdiff_t>(std::min(images.size(), i + kChunk)));
    for (auto& row : rows_of(impl_->net->forward(batch_of(part, impl_->geometry)))) out.push_back(std::move(row));
  }
  return out;
}

void LearnedTrainer::save(const std::string& path) const {
  torch::serialize::OutputArchive archive;
  archive.write("format", torch::tensor({kFormatVersion}, torch::kInt64));
  archive.write("input", torch::tensor({std::int64_t{impl_->geometry.rows}, std::int64_t{impl_->geometry.columns}},
                                       torch::kInt64));
  archive.write("geometry", torch::tensor({impl_->geometry.elevation_min_deg, impl_->geometry.elevation_max_deg,
                                           impl_->geometry.max_range_m},
                                          torch::kFloat64));
  LearnedNetConfig net = impl_->net_config;
  std::vector<std::int64_t> values;
  for (int* v : net_values(net)) values.push_back(*v);
  archive.write("net", torch::tensor(values, torch::kInt64));
  torch::serialize::OutputArchive module;
  impl_->net->save(module);
  archive.write("module", module);
  const std::string tmp = path + ".tmp";
  try {
    archive.save_to(tmp);
  } catch (const c10::Error& e) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw std::runtime_error(path + ": cannot write the weights (libtorch: " + first_line(e.what()) + ")");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw std::runtime_error(path + ": cannot rename " + tmp + " into place: " + ec.message());
}

std::int64_t LearnedTrainer::parameter_count() const {
  std::int64_t n = 0;
  for (const auto& p : impl_->net->parameters()) n += p.numel();
  return n;
}

}  // namespace kf
