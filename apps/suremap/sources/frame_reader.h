// The images `suremap run` streams (--images): a folder of .jpg/.jpeg/.png files (sorted by name), a text
// file listing one image path per line, a YUV4MPEG2 file (FILE.y4m) or a y4m stream on stdin ("-"). A y4m
// input is decoded (runtime/image/y4m.h) on a reader thread into a bounded queue of kQueueFrames frames: the
// reader waits while the queue is full, or with `realtime` drops the oldest queued frame (counted) so that
// the model always gets the newest one. A malformed y4m stream (bad frame line, truncated frame, a new header
// with another size) ends the input with an error after the good frames.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "runtime/format/status.h"
#include "runtime/image/image.h"

namespace sure::app {

class FrameReader {
 public:
  static constexpr int kQueueFrames = 4;  // y4m: decoded frames waiting at most

  virtual ~FrameReader() = default;
  virtual int frames() const = 0;         // the input's length; -1 when unknown (a live stream)
  virtual std::string input() const = 0;  // for messages: the folder, list or y4m path, or "stdin"
  virtual std::string describe()
      const = 0;  // report.json: "folder", "y4m 640x480 4:2:0 limited 30/1 fps", ...
  // The next frame (8-bit RGB at the source size) and its input number (its position in the input, counting
  // dropped frames); *end once the input is exhausted. A failed status: the input is malformed here (the
  // frames before were good). `name` is set to the frame's name for messages.
  virtual Status Next(ImageU8* img, int* number, std::string* name, bool* end) = 0;
  // Reads frame `number` again (loop windows); false when the input cannot be re-read (stdin).
  virtual bool Reread(int number, ImageU8* img) const = 0;
  virtual int dropped() const { return 0; }
  // The frame files of a folder or list input (nullptr for a stream).
  virtual const std::vector<std::string>* files() const { return nullptr; }
  // Ends the reading early (a signal): Next then reports the end of the input.
  virtual void Stop() {}
};

// Opens `images` (a folder, a list, FILE.y4m or "-"). For y4m the header is read here: a bad header is an
// error before anything is streamed.
Status OpenFrameReader(const std::string& images, bool realtime, std::unique_ptr<FrameReader>* out);

// A folder of .jpg/.jpeg/.png frames (sorted by name) or a text file listing one path per line (relative to
// the list's folder; '#' comments).
Status ListImages(const std::string& src, std::vector<std::string>* files);

}  // namespace sure::app
