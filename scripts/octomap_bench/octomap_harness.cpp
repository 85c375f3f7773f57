// OctoMap ray insertion of the frames exported by the foresee-ray example `octomap_compare`
// (`--export FILE`): each frame's world-frame points and its sensor origin, inserted with
// OcTree::insertPointCloud (one ray per point from the origin: free voxels along the ray,
// the end voxel occupied). Only insertPointCloud is timed; the file is read and the
// octomap::Pointcloud objects are built beforehand.
//
// File (little-endian): "FSRAYOB1", u32 frames, then per frame f64 origin[3], u32 n, f32 xyz[n][3].
//
// usage: octomap_harness FILE [--res 0.03,0.1] [--max-range 30] [--repeats 1] [--frames N]
//                            [--discretize] [--lazy] [--compiled-here]
// One "RESULT octomap ..." line per resolution (best of the repeats, each from an empty tree).

#include <octomap/octomap.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

namespace {

struct Frame {
  octomap::point3d origin;
  octomap::Pointcloud cloud;
};

template <typename T>
bool read_value(std::ifstream& in, T& v) {
  return static_cast<bool>(in.read(reinterpret_cast<char*>(&v), sizeof(T)));
}

std::vector<Frame> load(const char* path, size_t limit) {
  std::ifstream in(path, std::ios::binary);
  char magic[8];
  if (!in.read(magic, 8) || std::memcmp(magic, "FSRAYOB1", 8) != 0) {
    std::fprintf(stderr, "%s: not an FSRAYOB1 file\n", path);
    std::exit(2);
  }
  uint32_t n_frames = 0;
  read_value(in, n_frames);
  std::vector<Frame> frames;
  std::vector<float> xyz;
  for (uint32_t f = 0; f < n_frames && frames.size() < limit; ++f) {
    double o[3];
    uint32_t n = 0;
    if (!read_value(in, o) || !read_value(in, n)) {
      std::fprintf(stderr, "%s: truncated at frame %u\n", path, f);
      std::exit(2);
    }
    xyz.resize(static_cast<size_t>(n) * 3);
    if (n > 0 && !in.read(reinterpret_cast<char*>(xyz.data()), xyz.size() * sizeof(float))) {
      std::fprintf(stderr, "%s: truncated points at frame %u\n", path, f);
      std::exit(2);
    }
    Frame fr;
    fr.origin = octomap::point3d(static_cast<float>(o[0]), static_cast<float>(o[1]), static_cast<float>(o[2]));
    fr.cloud.reserve(n);
    for (uint32_t i = 0; i < n; ++i) fr.cloud.push_back(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
    frames.push_back(std::move(fr));
  }
  return frames;
}

std::vector<double> parse_list(const std::string& s) {
  std::vector<double> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(std::atof(item.c_str()));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr,
                 "usage: %s FILE [--res 0.03,0.1] [--max-range 30] [--repeats 1] [--frames N] [--discretize] "
                 "[--lazy] [--compiled-here]\n",
                 argv[0]);
    return 2;
  }
  std::vector<double> resolutions{0.03, 0.1};
  double max_range = 30.0;
  int repeats = 1;
  size_t limit = std::numeric_limits<size_t>::max();
  bool discretize = false, lazy = false, here = false;
  for (int i = 2; i < argc; ++i) {
    std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--res") resolutions = parse_list(next());
    else if (a == "--max-range") max_range = std::atof(next().c_str());
    else if (a == "--repeats") repeats = std::atoi(next().c_str());
    else if (a == "--frames") limit = std::strtoull(next().c_str(), nullptr, 10);
    else if (a == "--discretize") discretize = true;
    else if (a == "--lazy") lazy = true;
    else if (a == "--compiled-here") here = true;
    else {
      std::fprintf(stderr, "unknown argument %s\n", a.c_str());
      return 2;
    }
  }
  std::vector<Frame> frames = load(argv[1], limit);
  size_t points = 0;
  for (const Frame& f : frames) points += f.cloud.size();
  std::printf("octomap: %zu frames, %zu points, max range %.1f m, discretize %d, lazy %d\n",
              frames.size(), points, max_range, discretize ? 1 : 0, lazy ? 1 : 0);
  std::fflush(stdout);
  for (double res : resolutions) {
    double best = std::numeric_limits<double>::infinity();
    size_t leaves = 0, memory = 0;
    for (int r = 0; r < (repeats < 1 ? 1 : repeats); ++r) {
      octomap::OcTree tree(res);
      double secs = 0.0;
      for (const Frame& f : frames) {
        auto t0 = std::chrono::steady_clock::now();
        if (here)
          // A qualified (non-virtual) call: the template code of OccupancyOcTreeBase.hxx as
          // compiled into this harness (its flags), not the copy in liboctomap.so.
          tree.octomap::OccupancyOcTreeBase<octomap::OcTreeNode>::insertPointCloud(f.cloud, f.origin, max_range, lazy,
                                                                                   discretize);
        else
          tree.insertPointCloud(f.cloud, f.origin, max_range, lazy, discretize);
        secs += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      }
      if (lazy) tree.updateInnerOccupancy();
      if (secs < best) best = secs;
      leaves = tree.getNumLeafNodes();
      memory = tree.memoryUsage();
    }
    std::printf("RESULT octomap res=%g max_range=%g threads=1 frames=%zu points=%zu seconds=%.4f pps=%.0f leaves=%zu "
                "tree_mb=%.1f\n",
                res, max_range, frames.size(), points, best, points / best, leaves, memory / 1048576.0);
    std::fflush(stdout);
  }
  return 0;
}
