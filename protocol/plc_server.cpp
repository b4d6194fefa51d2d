// SPDX-License-Identifier: Apache-2.0
// PlcServer: the Modbus thread, its sockets, and the messages the daemon posts to it.
#include "protocol/plc_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <deque>
#include <future>
#include <list>
#include <mutex>
#include <optional>
#include <thread>
#include <variant>

#include "protocol/ip_allowlist.hpp"
#include "protocol/mbap_framer.hpp"
#include "protocol/plc_protocol.hpp"

namespace labelpose::protocol {

namespace {

using Clock = std::chrono::steady_clock;

struct Captured {
  std::uint16_t request_id;
};
struct CameraError {
  bool on;
};
struct Recipe {
  std::uint16_t number;
};
/// A reload's new options; the Modbus thread answers through `done`.
struct Reconfigure {
  ModbusOptions options;
  std::shared_ptr<std::promise<Status>> done;
};
using Message = std::variant<LocateOutcome, Captured, CameraError, Recipe, Reconfigure>;

/// Messages waiting for the Modbus thread. Outcomes come once per request, so a small bound only
/// guards against a runaway caller; the oldest message is dropped when it is exceeded.
constexpr std::size_t kMaxInbox = 256;

struct Connection {
  int fd = -1;
  ClientAccess access = ClientAccess::kReadWrite;
  MbapFramer framer;
  Clock::time_point last_rx;
  std::optional<std::uint32_t> peer_ipv4;  ///< host order; empty for a native IPv6 peer
};

/// What the allowlist says of a peer; IPv4-mapped IPv6 peers (a dual-stack "::" listener) are
/// judged by their IPv4 address, native IPv6 peers as addresses no list names.
ClientAccess classify_peer(const ClientPolicy& policy, std::optional<std::uint32_t> peer_ipv4) {
  return peer_ipv4 ? policy.classify(*peer_ipv4) : policy.classify_unlisted();
}

std::optional<std::uint32_t> peer_ipv4_of(const sockaddr_storage& peer) {
  if (peer.ss_family == AF_INET)
    return ntohl(reinterpret_cast<const sockaddr_in&>(peer).sin_addr.s_addr);
  if (peer.ss_family == AF_INET6) {
    const auto& a6 = reinterpret_cast<const sockaddr_in6&>(peer).sin6_addr;
    if (IN6_IS_ADDR_V4MAPPED(&a6)) {
      std::uint32_t v4 = 0;
      std::memcpy(&v4, &a6.s6_addr[12], 4);
      return ntohl(v4);
    }
  }
  return std::nullopt;
}

/// The listening socket for `listen`:`port` (an IPv4 or IPv6 literal; "::" is dual-stack, so
/// IPv4 clients reach it too). Written here rather than with modbus_tcp_pi_listen because that
/// resolves names, leaves IPV6_V6ONLY to the system default and reports errors only as errno.
Result<int> open_listener(const std::string& listen, int port) {
  const std::string where = (listen.find(':') != std::string::npos ? "[" + listen + "]" : listen) +
                            ":" + std::to_string(port);
  sockaddr_storage addr{};
  socklen_t addr_len = 0;
  int family = AF_INET;
  if (auto* a4 = reinterpret_cast<sockaddr_in*>(&addr);
      inet_pton(AF_INET, listen.c_str(), &a4->sin_addr) == 1) {
    a4->sin_family = AF_INET;
    a4->sin_port = htons(static_cast<std::uint16_t>(port));
    addr_len = sizeof(sockaddr_in);
  } else if (auto* a6 = reinterpret_cast<sockaddr_in6*>(&addr);
             inet_pton(AF_INET6, listen.c_str(), &a6->sin6_addr) == 1) {
    family = AF_INET6;
    a6->sin6_family = AF_INET6;
    a6->sin6_port = htons(static_cast<std::uint16_t>(port));
    addr_len = sizeof(sockaddr_in6);
  } else {
    return Error{"modbus: cannot listen on " + where + ": not an IPv4 or IPv6 address"};
  }
  const int fd = ::socket(family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) return Error{"modbus: cannot listen on " + where + ": " + std::strerror(errno)};
  const int on = 1, off = 0;
  setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on);
  if (family == AF_INET6) setsockopt(fd, IPPROTO_IPV6, IPV6_V6ONLY, &off, sizeof off);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), addr_len) != 0 || ::listen(fd, 16) != 0) {
    const int error = errno;
    std::string why = std::strerror(error);
    // The shipped unit grants no capability: say what a port below 1024 needs.
    if (error == EACCES && port > 0 && port < 1024)
      why +=
          " (a port below 1024 needs CAP_NET_BIND_SERVICE: install the drop-in "
          "systemd/labelposed-port502.conf, see docs/reliability.md)";
    ::close(fd);
    return Error{"modbus: cannot listen on " + where + ": " + why};
  }
  return fd;
}

int bound_port_of(int fd) {
  sockaddr_storage bound{};
  socklen_t len = sizeof bound;
  if (getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &len) != 0) return 0;
  if (bound.ss_family == AF_INET)
    return ntohs(reinterpret_cast<const sockaddr_in&>(bound).sin_port);
  if (bound.ss_family == AF_INET6)
    return ntohs(reinterpret_cast<const sockaddr_in6&>(bound).sin6_port);
  return 0;
}

}  // namespace

class PlcServerImpl {
 public:
  PlcServerImpl(ModbusOptions options, PlcHandler& handler)
      : options_(std::move(options)), handler_(handler) {}
  ~PlcServerImpl() { stop(); }

  Status start();
  void stop();
  Status reconfigure(const ModbusOptions& options);
  void post(Message message);
  [[nodiscard]] int bound_port() const { return bound_port_.load(); }
  [[nodiscard]] PlcServerCounters counters() const;

 private:
  void run();
  void accept_clients();
  /// Reads what is there; false when the connection must be closed.
  bool serve(Connection& c);
  void close_connection(Connection& c);
  void drain_inbox();
  /// On the Modbus thread: the new options, and a new listener when listen/port changed.
  Status apply(const ModbusOptions& options);

  ModbusOptions options_;  ///< the Modbus thread's once started
  PlcHandler& handler_;
  modbus_t* ctx_ = nullptr;
  int listen_fd_ = -1;
  int wake_fd_ = -1;
  std::thread thread_;
  std::atomic<bool> stopping_{false};
  std::atomic<int> bound_port_{0};

  std::mutex inbox_mutex_;
  std::deque<Message> inbox_;

  // Owned by the Modbus thread once started.
  std::unique_ptr<PlcProtocol> protocol_;
  ClientPolicy policy_;
  std::list<Connection> connections_;
  std::vector<Reconfigure> reconfigures_;
  modbus_mapping_t mapping_{};

  std::atomic<std::uint64_t> clients_{0}, accepted_{0}, rejected_{0}, requests_{0}, malformed_{0},
      refused_writes_{0}, idle_timeouts_{0}, commands_{0};
};

Status PlcServerImpl::start() {
  if (thread_.joinable()) return Status::Fail("modbus server already started");
  if (auto st = options_.validate(); !st) return st;
  auto policy = ClientPolicy::make(options_.allow, options_.readonly_allow);
  if (!policy) return Status::Fail(policy.error());
  policy_ = *policy;
  protocol_ = std::make_unique<PlcProtocol>(options_, handler_);

  // libmodbus reads and writes registers through a mapping; ours points at the protocol's own
  // register image so there is one copy of the truth.
  mapping_ = modbus_mapping_t{};
  mapping_.nb_registers = reg::kMapSize;
  mapping_.start_registers = 0;
  mapping_.tab_registers = protocol_->registers().data();

  // The context only frames replies (modbus_set_socket per connection); we own the sockets.
  ctx_ = modbus_new_tcp("0.0.0.0", options_.port);
  if (ctx_ == nullptr)
    return Status::Fail(std::string("modbus: cannot create a TCP context: ") +
                        modbus_strerror(errno));
  auto listener = open_listener(options_.listen, options_.port);
  if (!listener) {
    modbus_free(ctx_);
    ctx_ = nullptr;
    return Status::Fail(listener.error());
  }
  listen_fd_ = *listener;
  bound_port_ = bound_port_of(listen_fd_);
  {
    std::lock_guard lock(inbox_mutex_);
    wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  }
  if (wake_fd_ < 0) {
    ::close(listen_fd_);
    listen_fd_ = -1;
    modbus_free(ctx_);
    ctx_ = nullptr;
    return Status::Fail(std::string("modbus: eventfd: ") + std::strerror(errno));
  }
  stopping_ = false;
  thread_ = std::thread([this] { run(); });
  return Status::Ok();
}

Status PlcServerImpl::reconfigure(const ModbusOptions& options) {
  if (auto st = options.validate(); !st) return st;
  if (!thread_.joinable()) {
    options_ = options;
    return Status::Ok();
  }
  auto done = std::make_shared<std::promise<Status>>();
  auto result = done->get_future();
  post(Reconfigure{options, done});
  if (result.wait_for(std::chrono::seconds(5)) != std::future_status::ready)
    return Status::Fail("modbus: the server thread did not take the new options within 5 s");
  try {
    return result.get();
  } catch (const std::future_error&) {  // the server stopped with the message still queued
    return Status::Fail("modbus: the server stopped before it took the new options");
  }
}

Status PlcServerImpl::apply(const ModbusOptions& options) {
  auto policy = ClientPolicy::make(options.allow, options.readonly_allow);
  if (!policy) return Status::Fail(policy.error());
  if (options.listen != options_.listen || options.port != options_.port) {
    auto listener = open_listener(options.listen, options.port);
    if (!listener && options.port == options_.port && options.port != 0) {
      // The same port on another address can collide with our own socket: free it, retry,
      // and take the old one back if the new address still cannot be bound.
      ::close(listen_fd_);
      listener = open_listener(options.listen, options.port);
      if (!listener) {
        auto old = open_listener(options_.listen, options_.port);
        listen_fd_ = old ? *old : -1;
        return Status::Fail(listener.error() +
                            (old ? "" : "; and the old address could not be bound again"));
      }
    } else if (!listener) {
      return Status::Fail(listener.error());
    } else {
      ::close(listen_fd_);
    }
    listen_fd_ = *listener;
    bound_port_ = bound_port_of(listen_fd_);
    // Clients connected to the address we no longer serve: closed, they reconnect to the new.
    for (auto& c : connections_) ::close(c.fd);
    connections_.clear();
  }
  policy_ = *policy;
  for (auto it = connections_.begin(); it != connections_.end();) {
    it->access = classify_peer(policy_, it->peer_ipv4);
    if (it->access == ClientAccess::kRefused) {
      ++rejected_;
      ::close(it->fd);
      it = connections_.erase(it);
    } else {
      ++it;
    }
  }
  clients_ = connections_.size();
  protocol_->reconfigure(options);
  options_ = options;
  return Status::Ok();
}

void PlcServerImpl::stop() {
  if (!thread_.joinable()) return;
  stopping_ = true;
  const std::uint64_t one = 1;
  [[maybe_unused]] auto n = ::write(wake_fd_, &one, sizeof one);
  thread_.join();
  for (auto& c : connections_) ::close(c.fd);
  connections_.clear();
  clients_ = 0;
  ::close(listen_fd_);
  listen_fd_ = -1;
  {
    std::lock_guard lock(inbox_mutex_);
    ::close(wake_fd_);
    wake_fd_ = -1;
  }
  modbus_free(ctx_);
  ctx_ = nullptr;
}

void PlcServerImpl::post(Message message) {
  // The wake-up is written under the lock so a post racing stop() never writes to a closed fd.
  std::lock_guard lock(inbox_mutex_);
  if (inbox_.size() >= kMaxInbox) inbox_.pop_front();
  inbox_.push_back(std::move(message));
  if (wake_fd_ >= 0) {
    const std::uint64_t one = 1;
    [[maybe_unused]] auto n = ::write(wake_fd_, &one, sizeof one);
  }
}

PlcServerCounters PlcServerImpl::counters() const {
  PlcServerCounters c;
  c.clients = clients_;
  c.accepted = accepted_;
  c.rejected = rejected_;
  c.requests = requests_;
  c.malformed_frames = malformed_;
  c.refused_writes = refused_writes_;
  c.idle_timeouts = idle_timeouts_;
  c.commands = commands_;
  return c;
}

void PlcServerImpl::drain_inbox() {
  std::deque<Message> messages;
  {
    std::lock_guard lock(inbox_mutex_);
    messages.swap(inbox_);
  }
  for (auto& m : messages) {
    if (auto* o = std::get_if<LocateOutcome>(&m)) {
      protocol_->apply_outcome(*o);
    } else if (auto* c = std::get_if<Captured>(&m)) {
      protocol_->apply_captured(c->request_id);
    } else if (auto* e = std::get_if<CameraError>(&m)) {
      protocol_->set_camera_error(e->on);
    } else if (auto* r = std::get_if<Recipe>(&m)) {
      protocol_->set_recipe(r->number);
    } else if (auto* n = std::get_if<Reconfigure>(&m)) {
      // Applied at the top of the loop: it may close connections the loop is iterating over.
      reconfigures_.push_back(std::move(*n));
    }
  }
}

void PlcServerImpl::accept_clients() {
  for (;;) {
    sockaddr_storage peer{};
    socklen_t len = sizeof peer;
    const int fd =
        accept4(listen_fd_, reinterpret_cast<sockaddr*>(&peer), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;  // EAGAIN: no more; other errors: try again on the next wake-up
    const auto peer_ipv4 = peer_ipv4_of(peer);
    const ClientAccess access = classify_peer(policy_, peer_ipv4);
    if (access == ClientAccess::kRefused ||
        connections_.size() >= static_cast<std::size_t>(options_.max_clients)) {
      // Counted before the close so whoever sees the close also sees the count.
      ++rejected_;
      ::close(fd);
      continue;
    }
    // Replies are small and latency matters more than packet count.
    const int on = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
    connections_.push_back(Connection{fd, access, MbapFramer{}, Clock::now(), peer_ipv4});
    ++accepted_;
    clients_ = connections_.size();
  }
}

bool PlcServerImpl::serve(Connection& c) {
  std::uint8_t buffer[1024];
  const ssize_t n = ::recv(c.fd, buffer, sizeof buffer, 0);
  if (n == 0) return false;
  if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
  c.last_rx = Clock::now();
  c.framer.feed({buffer, static_cast<std::size_t>(n)});
  for (;;) {
    const auto next = c.framer.next();
    if (next == MbapFramer::Next::kNeedMore) return true;
    if (next == MbapFramer::Next::kMalformed) {
      ++malformed_;
      return false;
    }
    // libmodbus may read a few bytes past a short PDU; give it a full-size, zeroed buffer.
    std::uint8_t adu[kMaxAduBytes] = {};
    const auto frame = c.framer.frame();
    std::copy(frame.begin(), frame.end(), adu);
    const auto verdict = protocol_->handle_request(frame, c.access);
    commands_ = protocol_->commands();
    refused_writes_ = protocol_->refused_writes();
    if (verdict.action == RequestVerdict::Action::kClose) {
      ++malformed_;
      return false;
    }
    modbus_set_socket(ctx_, c.fd);
    const int sent = verdict.action == RequestVerdict::Action::kReply
                         ? modbus_reply(ctx_, adu, static_cast<int>(frame.size()), &mapping_)
                         : modbus_reply_exception(ctx_, adu, verdict.exception_code);
    ++requests_;
    // A client that does not read its replies until the socket buffer is full is dropped.
    if (sent < 0) return false;
  }
}

void PlcServerImpl::close_connection(Connection& c) {
  ::close(c.fd);
  c.fd = -1;
}

void PlcServerImpl::run() {
  auto next_heartbeat = Clock::now() + std::chrono::seconds(1);
  std::vector<pollfd> fds;
  while (!stopping_) {
    for (auto& r : reconfigures_) r.done->set_value(apply(r.options));
    reconfigures_.clear();
    const auto now = Clock::now();
    const auto idle_timeout = std::chrono::seconds(options_.idle_timeout_s);  // may be reloaded
    while (now >= next_heartbeat) {
      protocol_->heartbeat_tick();
      next_heartbeat += std::chrono::seconds(1);
    }
    auto deadline = next_heartbeat;
    if (options_.idle_timeout_s > 0) {
      for (auto it = connections_.begin(); it != connections_.end();) {
        if (now - it->last_rx >= idle_timeout) {
          ++idle_timeouts_;
          ::close(it->fd);
          it = connections_.erase(it);
        } else {
          deadline = std::min(deadline, it->last_rx + idle_timeout);
          ++it;
        }
      }
      clients_ = connections_.size();
    }

    fds.clear();
    fds.push_back({wake_fd_, POLLIN, 0});
    fds.push_back({listen_fd_, POLLIN, 0});
    for (const auto& c : connections_) fds.push_back({c.fd, POLLIN, 0});
    const auto wait_ms =
        std::chrono::ceil<std::chrono::milliseconds>(deadline - Clock::now()).count();
    const int ready = ::poll(fds.data(), fds.size(), static_cast<int>(std::max<long>(wait_ms, 0)));
    if (ready < 0 && errno != EINTR) break;
    if (ready > 0 && (fds[0].revents & POLLIN)) {
      std::uint64_t count = 0;
      [[maybe_unused]] auto n = ::read(wake_fd_, &count, sizeof count);
    }
    drain_inbox();
    if (ready <= 0) continue;
    // Requests from the clients that were polled; new connections are polled next round.
    std::size_t i = 2;
    for (auto it = connections_.begin(); it != connections_.end(); ++i) {
      const short revents = fds[i].revents;
      bool keep = true;
      if (revents & (POLLIN | POLLHUP | POLLERR)) keep = serve(*it);
      if (!keep) {
        close_connection(*it);
        it = connections_.erase(it);
      } else {
        ++it;
      }
      // Outcomes posted while we served a request are applied before the next client's turn.
      drain_inbox();
    }
    clients_ = connections_.size();
    if (fds[1].revents & POLLIN) accept_clients();
  }
}

PlcServer::PlcServer(ModbusOptions options, PlcHandler& handler)
    : impl_(std::make_unique<PlcServerImpl>(std::move(options), handler)) {}
PlcServer::~PlcServer() { stop(); }
Status PlcServer::start() { return impl_->start(); }
void PlcServer::stop() { impl_->stop(); }
Status PlcServer::reconfigure(const ModbusOptions& options) { return impl_->reconfigure(options); }
int PlcServer::bound_port() const { return impl_->bound_port(); }
void PlcServer::publish_captured(std::uint16_t request_id) { impl_->post(Captured{request_id}); }
void PlcServer::publish_outcome(const LocateOutcome& outcome) { impl_->post(outcome); }
void PlcServer::set_camera_error(bool camera_error) { impl_->post(CameraError{camera_error}); }
void PlcServer::set_recipe(std::uint16_t recipe_number) { impl_->post(Recipe{recipe_number}); }
PlcServerCounters PlcServer::counters() const { return impl_->counters(); }

}  // namespace labelpose::protocol
