// Where the Corrector's settled frames go (corrector.h, SpillSettled): an append-only file of fixed-size
// records, one per frame in frame order, each the frame's pose in every stage (Stage order raw, gn, scale,
// full; the 4×4 matrix, column-major doubles, as Eigen stores it), so a pose reads back bit for bit. The file
// is unnamed (O_TMPFILE) in the folder given, else in the system's temporary folder, and gone once closed.
// Writes and reads use explicit offsets (pwrite / pread): reading never moves where records are appended.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <functional>
#include <string>
#include <vector>

#include "surecore/status.h"

namespace sure::core {

class ChainSpill {
 public:
  static constexpr int kStages = 4;
  using Record = std::array<Eigen::Isometry3d, kStages>;  // one frame's pose per stage
  using Visit = std::function<void(int frame, const Eigen::Isometry3d& world_T_cam)>;

  ChainSpill() = default;
  ~ChainSpill();
  ChainSpill(const ChainSpill&) = delete;
  ChainSpill& operator=(const ChainSpill&) = delete;

  Status Open(const std::string& dir);
  bool is_open() const { return fd_ >= 0; }
  int frames() const { return frames_; }  // records written
  // Appends the records of frames [frames(), frames() + records.size()).
  Status Append(const std::vector<Record>& records);
  // Visits stage `stage`'s poses of frames [from, to) (within [0, frames())), in order.
  Status Read(int stage, int from, int to, const Visit& visit) const;

 private:
  std::string Named(const char* what) const;  // an error message naming the file
  int fd_ = -1;
  int frames_ = 0;
  std::string where_;  // the folder holding the file, for messages
};

}  // namespace sure::core
