#include "store/sql_connection.h"

#include "base/check.h"

namespace efase::store::internal {

Query& Query::BindInt(int index, int64_t value) {
  if (impl_) Keep(impl_->BindInt(index, value));
  return *this;
}

Query& Query::BindDouble(int index, double value) {
  if (impl_) Keep(impl_->BindDouble(index, value));
  return *this;
}

Query& Query::BindText(int index, std::string_view text) {
  if (impl_) Keep(impl_->BindText(index, text));
  return *this;
}

Query& Query::BindTextOrNull(int index, std::string_view text) {
  return text.empty() ? BindNull(index) : BindText(index, text);
}

Query& Query::BindNull(int index) {
  if (impl_) Keep(impl_->BindNull(index));
  return *this;
}

Query& Query::BindBlob(int index, const void* data, size_t bytes) {
  if (impl_) Keep(impl_->BindBlob(index, data, bytes));
  return *this;
}

bool Query::Next() {
  if (!status_.ok() || done_ || !impl_) return false;
  bool row = false;
  Keep(impl_->Step(&row));
  if (!row) done_ = true;
  return row && status_.ok();
}

Status Query::Run() {
  while (Next()) {
  }
  return status_;
}

Transaction::~Transaction() {
  if (active_) (void)db_.Rollback();
}

Status Transaction::Begin(Mode mode) {
  EFASE_CHECK(!active_) << "transaction begun twice";
  EFASE_RETURN_IF_ERROR(db_.Begin(mode));
  active_ = true;
  return Status::Ok();
}

Status Transaction::Commit() {
  EFASE_CHECK(active_) << "commit without a transaction";
  EFASE_RETURN_IF_ERROR(db_.Commit());
  active_ = false;
  return Status::Ok();
}

Status Connection::Notify(const std::string& channel) {
  (void)channel;
  return Status::Ok();
}

Result<std::unique_ptr<Connection>> Connection::OpenListener(const std::string& channel) {
  (void)channel;
  return std::unique_ptr<Connection>();
}

Result<bool> Connection::WaitForNotification(double timeout_s) {
  (void)timeout_s;
  return false;
}

}  // namespace efase::store::internal
