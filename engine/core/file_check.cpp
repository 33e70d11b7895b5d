#include "core/file_check.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace corrode {
namespace {

const char* kindOf(mode_t m) {
    if (S_ISREG(m)) return "a regular file";
    if (S_ISDIR(m)) return "a folder";
    if (S_ISFIFO(m)) return "a FIFO";
    if (S_ISCHR(m)) return "a character device";
    if (S_ISBLK(m)) return "a block device";
    if (S_ISSOCK(m)) return "a socket";
    return "not a regular file";
}

std::string mib(int64_t b) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.0f MiB", double(b) / double(1 << 20));
    return buf;
}

}  // namespace

std::string describePathKind(const std::string& path) {
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) return {};
    return kindOf(st.st_mode);
}

FILE* openRegularFile(const std::string& path, int64_t maxBytes, const char* what, int64_t* bytes,
                      std::string* error) {
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) {
        const int err = errno;
        *error = err == ENOENT || err == ENOTDIR ? std::string("no such file") : "cannot be read: " + std::string(std::strerror(err));
        return nullptr;
    }
    if (!S_ISREG(st.st_mode)) {  // checked before the open: opening a FIFO could block
        *error = std::string("is ") + kindOf(st.st_mode) + ", not " + what;
        return nullptr;
    }
    const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        *error = std::string("cannot be read: ") + std::strerror(errno);
        return nullptr;
    }
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {  // swapped since the stat
        *error = std::string("is ") + kindOf(st.st_mode) + ", not " + what;
        ::close(fd);
        return nullptr;
    }
    if (int64_t(st.st_size) > maxBytes) {
        *error = std::to_string(int64_t(st.st_size)) + " bytes is larger than " + what + " may be (" +
                 mib(maxBytes) + ")";
        ::close(fd);
        return nullptr;
    }
    // Regular files never block; clear O_NONBLOCK anyway so reads behave as usual.
    ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
    FILE* f = ::fdopen(fd, "rb");
    if (!f) {
        *error = std::string("cannot be read: ") + std::strerror(errno);
        ::close(fd);
        return nullptr;
    }
    *bytes = int64_t(st.st_size);
    return f;
}

bool readRegularFile(const std::string& path, int64_t maxBytes, const char* what, std::string* text,
                     std::string* error) {
    int64_t bytes = 0;
    FILE* f = openRegularFile(path, maxBytes, what, &bytes, error);
    if (!f) return false;
    text->clear();
    text->reserve(size_t(bytes));
    char buf[1 << 16];
    size_t n;
    // At most maxBytes even if the file grows while it is read.
    while (int64_t(text->size()) <= maxBytes && (n = std::fread(buf, 1, sizeof buf, f)) > 0) text->append(buf, n);
    const bool bad = std::ferror(f) != 0;
    const int err = errno;
    std::fclose(f);
    if (bad) {
        *error = std::string("cannot be read: ") + std::strerror(err ? err : EIO);
        return false;
    }
    if (int64_t(text->size()) > maxBytes) {
        *error = "grew past " + mib(maxBytes) + " while it was read";
        return false;
    }
    return true;
}

}  // namespace corrode
