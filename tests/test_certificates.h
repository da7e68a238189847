// A throwaway CA, a server certificate for 127.0.0.1 and a client certificate, made with
// openssl in a folder of this process's own, for the TLS tests.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <string>

#include <unistd.h>

#include "io/text_file.h"

namespace neuropose::test_support {

// Runs a shell command; true when it exits 0.
inline bool Run(const std::string& command) { return std::system(command.c_str()) == 0; }

// A CA, a server certificate for 127.0.0.1 and a client certificate, made by openssl.
class Certificates {
 public:
  Certificates() {
    dir_ = std::filesystem::temp_directory_path() / ("neuropose-tls-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
    const std::string d = dir_.string();
    const std::string quiet = " >/dev/null 2>&1";
    ok_ = Run("cd " + d +
              " && openssl req -x509 -newkey rsa:2048 -nodes -days 2 -subj /CN=test-ca"
              " -keyout ca.key -out ca.pem" +
              quiet) &&
          Run("cd " + d + " && printf 'subjectAltName=IP:127.0.0.1,DNS:localhost' > san.ext") &&
          Run("cd " + d +
              " && openssl req -newkey rsa:2048 -nodes -subj /CN=127.0.0.1"
              " -keyout server.key -out server.csr" +
              quiet) &&
          Run("cd " + d +
              " && openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key"
              " -CAcreateserial -days 2 -extfile san.ext -out server.pem" +
              quiet) &&
          Run("cd " + d +
              " && openssl req -newkey rsa:2048 -nodes -subj /CN=robot"
              " -keyout client.key -out client.csr" +
              quiet) &&
          Run("cd " + d +
              " && openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key"
              " -CAcreateserial -days 2 -out client.pem" +
              quiet);
  }
  ~Certificates() { std::filesystem::remove_all(dir_); }
  bool ok() const { return ok_; }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string text(const std::string& name) const {
    return io::ReadTextFile((dir_ / name).string()).value_or("");
  }

 private:
  std::filesystem::path dir_;
  bool ok_ = false;
};

}  // namespace neuropose::test_support
