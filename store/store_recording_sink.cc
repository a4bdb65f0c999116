#include "store/store_recording_sink.h"

#include "base/check.h"

namespace efase::store {

StoreRecordingSink::StoreRecordingSink(RecordingStore* store, int64_t recording, int64_t end_frame)
    : store_(store), recording_(recording), end_frame_(end_frame) {
  EFASE_CHECK(store_ != nullptr) << "a recording sink needs a store";
  EFASE_CHECK(end_frame_ >= 0) << "negative end frame " << end_frame_;
}

Status StoreRecordingSink::Append(const float* xyz, int64_t frames) {
  if (frames == 0) return Status::Ok();
  EFASE_RETURN_IF_ERROR(store_->AppendRecordingFrames(recording_, xyz, frames));
  end_frame_ += frames;
  return Status::Ok();
}

Status StoreRecordingSink::AppendGap(int64_t frames, const std::string& reason) {
  if (frames == 0) return Status::Ok();
  EFASE_RETURN_IF_ERROR(store_->AppendRecordingGap(recording_, {end_frame_, frames, reason}));
  end_frame_ += frames;
  return Status::Ok();
}

}  // namespace efase::store
