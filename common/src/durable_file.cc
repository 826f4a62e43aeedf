#include "himm/common/durable_file.h"

#include <fcntl.h>
#include <unistd.h>

namespace himm {

Status FsyncPath(const std::string& path, bool directory) {
  const int fd = ::open(path.c_str(), (directory ? O_RDONLY | O_DIRECTORY : O_RDONLY) | O_CLOEXEC);
  if (fd < 0) return Status::Unavailable("cannot open " + path + " to sync it");
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0) return Status::Unavailable("fsync of " + path + " failed");
  return Status::Ok();
}

}  // namespace himm
