#pragma once

#include <stdexcept>
#include <string>

namespace patrol::storage {

/// Why a storage operation failed, so the daemon can answer a user (or systemd) usefully.
enum class StorageErrorKind {
  kNotADatabase,  ///< the file exists but is not SQLite (or its header is destroyed)
  kCorrupt,       ///< SQLite found damaged pages
  kNewerSchema,   ///< written by a newer patrold; refused so nothing is overwritten
  kReadOnly,      ///< the file or its directory cannot be written
  kDiskFull,      ///< no space left: the transaction was rolled back, nothing partial
  kBusy,          ///< another connection held the lock past the busy timeout
  kCannotOpen,    ///< missing directory, permissions
  kConstraint,    ///< a row broke a constraint (unknown id, duplicate name)
  kNotFound,      ///< no row with that id
  kOutdated,      ///< written by an older patrold in a form this one no longer reads
  kOther,
};

class StorageError : public std::runtime_error {
 public:
  StorageError(StorageErrorKind kind, const std::string& what)
      : std::runtime_error(what), kind_(kind) {}
  StorageErrorKind kind() const { return kind_; }

 private:
  StorageErrorKind kind_;
};

/// A short name of `kind` for logs and API problem types ("disk_full").
const char* to_string(StorageErrorKind kind);

}  // namespace patrol::storage
