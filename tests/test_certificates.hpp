#pragma once
// Self-signed certificates made at run time with the openssl command (never committed): the
// server's (CN=localhost, SAN IP:127.0.0.1 and DNS:localhost), a client's for mutual TLS (its
// own CA, so the server takes it as --tls-client-ca), and an unrelated one (a wrong CA).

#include <cstdlib>
#include <fstream>
#include <stdexcept>
#include <string>

namespace srd::test {

struct TestCertificates {
  std::string server_cert, server_key;
  std::string client_cert, client_key;
  std::string other_cert, other_key;
};

// A 2048-bit RSA key and a self-signed certificate for `subject` in DIR/NAME.{crt,key}.
inline void make_self_signed(const std::string& dir, const std::string& name, const std::string& subject,
                             const std::string& san) {
  const std::string command = "openssl req -x509 -newkey rsa:2048 -nodes -days 2 -subj " + subject +
                              " -addext subjectAltName=" + san + " -keyout " + dir + "/" + name + ".key -out " + dir +
                              "/" + name + ".crt >/dev/null 2>&1";
  if (std::system(command.c_str()) != 0) throw std::runtime_error("openssl failed: " + command);
}

inline TestCertificates make_certificates(const std::string& dir) {
  make_self_signed(dir, "server", "/CN=localhost", "IP:127.0.0.1,DNS:localhost");
  make_self_signed(dir, "client", "/CN=srd-client", "DNS:srd-client");
  make_self_signed(dir, "other", "/CN=localhost", "IP:127.0.0.1,DNS:localhost");
  return {dir + "/server.crt", dir + "/server.key", dir + "/client.crt",
          dir + "/client.key", dir + "/other.crt",  dir + "/other.key"};
}

// Writes `text` to `path` and returns the path.
inline std::string write_file(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

}  // namespace srd::test
