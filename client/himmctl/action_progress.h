#pragma once

// How himmctl follows one of himmd's actions: a progress bar drawn from the goal's feedback
// and Ctrl-C (or SIGTERM) turned into a cancel of the goal.

#include <iostream>
#include <memory>
#include <string>
#include <utility>

#include "himm/common/mutex.h"

#include "command.h"
#include "progress.h"

namespace himm::ctl {

template <typename P>  // DistillProgress, ImportProgress: done and total
class ActionProgress {
 public:
  // `show`: draw the bar; `canceling`: what stderr says on Ctrl-C. `stop` must outlive it.
  ActionProgress(StopSignals& stop, std::string label, bool show, std::string canceling)
      : stop_(stop), label_(std::move(label)), show_(show), canceling_(std::move(canceling)) {}

  client::ActionControl<P> Control() {
    client::ActionControl<P> c;
    c.on_progress = [this](const P& p) {
      MutexLock lock(mu_);
      if (!show_) return;
      if (!bar_) bar_ = std::make_unique<Progress>(label_, p.total);
      bar_->Update(p.done);
    };
    c.cancel = [this] {
      if (!canceled_ && stop_.Came()) {
        canceled_ = true;
        std::cerr << "\nhimmctl: canceling; " << canceling_ << "\n";
      }
      return canceled_;
    };
    return c;
  }

  // Ends the bar's line; call when the goal is over.
  void Finish() {
    MutexLock lock(mu_);
    if (bar_) bar_->Finish();
  }

 private:
  StopSignals& stop_;
  const std::string label_;
  const bool show_;
  const std::string canceling_;
  Mutex mu_;
  std::unique_ptr<Progress> bar_ HIMM_GUARDED_BY(mu_);
  bool canceled_ = false;  // the polling thread's only
};

}  // namespace himm::ctl
