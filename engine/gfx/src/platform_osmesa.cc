// OSMesa, loaded with dlopen: libOSMesa exports its own gl* symbols, and linking it next to
// glvnd's libEGL/libGL would make those symbols collide. Loaded on demand, it stays private.
#include <GL/osmesa.h>
#include <dlfcn.h>

#include <string>
#include <vector>

#include "platform_impl.h"
#include "sar/core/error.h"

namespace sar::gfx::internal {
namespace {

struct OsMesaApi {
  void* lib = nullptr;
  decltype(&OSMesaCreateContextAttribs) create = nullptr;
  decltype(&OSMesaMakeCurrent) make_current = nullptr;
  decltype(&OSMesaDestroyContext) destroy = nullptr;
  decltype(&OSMesaGetProcAddress) get_proc = nullptr;
};

const OsMesaApi& Api() {
  static const OsMesaApi api = [] {
    OsMesaApi a;
    for (const char* name : {"libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"}) {
      a.lib = dlopen(name, RTLD_NOW | RTLD_LOCAL);
      if (a.lib) break;
    }
    if (!a.lib) return a;
    a.create = reinterpret_cast<decltype(a.create)>(dlsym(a.lib, "OSMesaCreateContextAttribs"));
    a.make_current = reinterpret_cast<decltype(a.make_current)>(dlsym(a.lib, "OSMesaMakeCurrent"));
    a.destroy = reinterpret_cast<decltype(a.destroy)>(dlsym(a.lib, "OSMesaDestroyContext"));
    a.get_proc = reinterpret_cast<decltype(a.get_proc)>(dlsym(a.lib, "OSMesaGetProcAddress"));
    return a;
  }();
  return api;
}

class OsMesaPlatform final : public Platform {
 public:
  OsMesaPlatform() : Platform(PlatformKind::kOsMesa) {
    const OsMesaApi& api = Api();
    if (!api.lib)
      throw InputError({"", 0, 0, "--platform"}, "OSMesa: libOSMesa.so.8 not found (Debian package libosmesa6)");
    if (!api.create || !api.make_current || !api.get_proc) {
      throw InputError({"", 0, 0, "--platform"}, "OSMesa: library lacks OSMesaCreateContextAttribs (Mesa too old)");
    }
    const int attribs[] = {OSMESA_FORMAT,
                           OSMESA_RGBA,
                           OSMESA_DEPTH_BITS,
                           24,
                           OSMESA_PROFILE,
                           OSMESA_CORE_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION,
                           4,
                           OSMESA_CONTEXT_MINOR_VERSION,
                           5,
                           0};
    context_ = api.create(attribs, nullptr);
    if (!context_) throw InputError({"", 0, 0, "--platform"}, "OSMesa: cannot create an OpenGL 4.5 core context");
    InitGl();
  }
  ~OsMesaPlatform() override {
    if (context_) Api().destroy(context_);
  }

 protected:
  void MakeCurrentImpl() override {
    // OSMesa needs a colour buffer to be current; rendering goes to FBOs, so 1x1 is enough.
    if (!Api().make_current(context_, pixel_.data(), GL_UNSIGNED_BYTE, 1, 1)) {
      throw InputError({"", 0, 0, "--platform"}, "OSMesa: OSMesaMakeCurrent failed");
    }
  }
  GetProc ProcLoader() const override {
    return [](const char* name) { return reinterpret_cast<void*>(Api().get_proc(name)); };
  }

 private:
  OSMesaContext context_ = nullptr;
  std::vector<unsigned char> pixel_ = std::vector<unsigned char>(4);
};

}  // namespace

std::unique_ptr<Platform> CreateOsMesaPlatform() { return std::make_unique<OsMesaPlatform>(); }

}  // namespace sar::gfx::internal
