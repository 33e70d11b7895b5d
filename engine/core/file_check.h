#pragma once
// Input files from users (scenes, OBJ meshes, replays, checkpoints) are opened through these, so
// a path naming a folder, a FIFO, a device (/dev/zero) or a file too large for its kind is
// rejected with a message that says what it is, instead of reading until memory runs out or
// blocking forever (issue 28). The file is opened without blocking (O_NONBLOCK) and checked with
// fstat on the open descriptor, so a path swapped between a check and the open is caught too.

#include <cstdint>
#include <cstdio>
#include <string>

namespace corrode {

// What a path is, for messages: "a folder", "a FIFO", "a character device", "a block device",
// "a socket", "a regular file", or "" when it does not exist.
std::string describePathKind(const std::string& path);

// Opens `path` for reading ("rb") when it is a regular file of at most maxBytes; on success
// returns the FILE* (the caller closes it) and sets *bytes to its size. On failure returns
// nullptr and sets *error to the reason (without the path, which callers put first in their own
// words): "no such file", "is a folder,
// not <what>", "is a FIFO, not <what>" (and so on), "N bytes is larger than <what> may be (M MiB)"
// or "cannot be read: <errno text>". `what` names the kind with its article ("an OBJ file").
FILE* openRegularFile(const std::string& path, int64_t maxBytes, const char* what, int64_t* bytes,
                      std::string* error);

// The whole file into *text through openRegularFile (same messages); false on failure.
bool readRegularFile(const std::string& path, int64_t maxBytes, const char* what, std::string* text,
                     std::string* error);

}  // namespace corrode
