#include "database.h"

namespace himm::server {

// A queued write: runs inside the writer's transaction (within its own savepoint) and
// reports its Status through the promise once the transaction is durable.
struct Database::WriteOp {
  std::function<Status(Connection&)> apply;
  std::promise<Status> done;
};

Result<std::unique_ptr<Database>> Database::Open(const StoreOptions& options, const Clock& clock) {
  if (options.backend == "sqlite") return OpenSqliteDatabase(options, clock);
  if (options.backend == "postgresql") return OpenPostgresDatabase(options, clock);
  return Status::InvalidArgument("store.backend must be 'sqlite' or 'postgresql', not '" +
                                 options.backend + "'");
}

Database::Database(StoreOptions options, const Clock& clock, Dialect dialect)
    : options_(std::move(options)), clock_(clock), dialect_(dialect) {}

// Backends call Close in their own destructor, while their hooks still exist; this one only
// catches a backend that failed before its writer started.
Database::~Database() { (void)Close(); }

Status Database::Start(std::unique_ptr<Connection> writer) {
  for (size_t i = 0; i < std::max<size_t>(1, options_.read_connections); ++i) {
    HIMM_ASSIGN_OR_RETURN(auto conn, Connect(false));
    MutexLock lock(readers_mu_);  // no reader runs yet; the analysis asks for it all the same
    idle_readers_.push_back(std::move(conn));
  }
  writer_conn_ = std::move(writer);
  writer_ = std::thread([this] { WriterLoop(); });
  return Status::Ok();
}

Result<std::unique_ptr<Connection>> Database::TakeReader() const {
  std::unique_ptr<Connection> conn;
  {
    MutexLock lock(readers_mu_);
    readers_cv_.Wait(lock, [&]() HIMM_REQUIRES(readers_mu_) {
      return !idle_readers_.empty() || readers_closed_;
    });
    if (idle_readers_.empty()) return Status::Unavailable("store is closed");
    conn = std::move(idle_readers_.back());
    idle_readers_.pop_back();
  }
  if (conn->Healthy()) return conn;
  Result<std::unique_ptr<Connection>> fresh = Connect(false);
  if (fresh.ok()) return fresh;
  ReturnReader(std::move(conn));  // the next read tries again
  return fresh.status().WithContext("reconnecting a reader");
}

void Database::ReturnReader(std::unique_ptr<Connection> conn) const {
  {
    MutexLock lock(readers_mu_);
    idle_readers_.push_back(std::move(conn));
  }
  readers_cv_.NotifyOne();
}

Status Database::Write(std::function<Status(Connection&)> apply) {
  auto op = std::make_unique<WriteOp>();
  op->apply = std::move(apply);
  auto done = op->done.get_future();
  {
    MutexLock lock(queue_mu_);
    if (closed_) return Status::Unavailable("store is shutting down");
    if (queue_.size() >= options_.write_queue_capacity) {
      return Status::Unavailable("write queue is full (" +
                                 std::to_string(options_.write_queue_capacity) +
                                 " pending writes); retry later");
    }
    queue_.push_back(std::move(op));
  }
  queue_cv_.NotifyOne();
  Status st = done.get();
  if (st.ok()) RetakeSpace();
  return st;
}

Status Database::WriteUsingReserve(const std::function<Status(Connection&)>& apply) {
  Status st = Write(apply);
  if (st.code() == Code::kResourceExhausted && FreeSpace(st)) st = Write(apply);
  return st;
}

bool Database::FreeSpace(const Status&) { return false; }

void Database::WriterLoop() {
  std::vector<std::unique_ptr<WriteOp>> batch;
  while (true) {
    {
      MutexLock lock(queue_mu_);
      queue_cv_.Wait(lock, [&]() HIMM_REQUIRES(queue_mu_) { return !queue_.empty() || closed_; });
      if (queue_.empty()) return;  // closed and drained
      while (!queue_.empty() && batch.size() < options_.max_batch) {
        batch.push_back(std::move(queue_.front()));
        queue_.pop_front();
      }
    }
    CommitBatch(batch);
    batch.clear();
  }
}

// One transaction for the whole batch; each op in its own savepoint so that a failing op
// rolls back alone. Results are released only after COMMIT returned: a COMMIT whose answer
// was lost with the connection fails every op of the batch (the client's retry is a
// duplicate if it was committed after all).
void Database::CommitBatch(std::vector<std::unique_ptr<WriteOp>>& batch) {
  Status txn = Status::Ok();
  if (!writer_conn_->Healthy()) {
    Result<std::unique_ptr<Connection>> fresh = Connect(true);
    if (fresh.ok()) {
      writer_conn_ = std::move(fresh).value();
    } else {
      txn = fresh.status().WithContext("reconnecting the writer");
    }
  }
  Connection& c = *writer_conn_;
  std::vector<Status> results(batch.size());
  if (txn.ok()) txn = c.Exec(BeginSql());
  if (txn.ok()) {
    for (size_t i = 0; i < batch.size(); ++i) {
      Status sp = c.Exec("SAVEPOINT op");
      if (!sp.ok()) {
        results[i] = sp;
        if (!c.InTransaction()) {
          txn = sp;
          break;
        }
        continue;
      }
      results[i] = batch[i]->apply(c);
      if (!results[i].ok() && !c.InTransaction()) {
        // The engine rolled the whole transaction back (a full disk, an I/O error, a lost
        // connection): nothing of this batch is stored, and the op's error is why.
        txn = results[i];
        break;
      }
      if (!results[i].ok()) (void)c.Exec("ROLLBACK TO op");
      (void)c.Exec("RELEASE op");
    }
    if (txn.ok()) txn = c.Exec("COMMIT");
    if (!txn.ok() && c.InTransaction()) (void)c.Exec("ROLLBACK");
  }
  if (txn.ok()) {
    Committed(c);
    MutexLock lock(observer_mu_);
    if (observer_) observer_(c);
  }
  for (size_t i = 0; i < batch.size(); ++i) {
    batch[i]->done.set_value(txn.ok() ? results[i] : txn.WithContext("commit failed"));
  }
}

void Database::ObserveCommits(std::function<void(Connection&)> observer) {
  MutexLock lock(observer_mu_);
  observer_ = std::move(observer);
}

size_t Database::queue_depth() const {
  MutexLock lock(queue_mu_);
  return queue_.size();
}

Status Database::Close() {
  {
    MutexLock lock(queue_mu_);
    if (closed_) return Status::Ok();
    closed_ = true;
  }
  queue_cv_.NotifyAll();
  if (writer_.joinable()) writer_.join();
  Status st = writer_conn_ ? Finish(*writer_conn_) : Status::Ok();
  {
    MutexLock lock(readers_mu_);
    readers_closed_ = true;
    idle_readers_.clear();
  }
  readers_cv_.NotifyAll();
  writer_conn_.reset();
  return st;
}

}  // namespace himm::server
