// OSMesa backend of the Renderer: a compatibility-profile GL 3.3 context on llvmpipe rendering
// into a framebuffer object with three colour attachments (BGR colour, float camera z, int id).
#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <map>
#include <string>

#include "movedepth/viz/renderer.h"

namespace movedepth {
namespace {

const char* kMeshVs = R"(#version 330 core
layout(location = 0) in vec3 pos;
layout(location = 1) in vec2 uv;
layout(location = 2) in vec3 nrm;
uniform mat4 cam_from_object;
uniform mat3 world_from_object_rot;
uniform vec4 proj;   // 2fx/W, 2(cx+.5)/W-1, 2fy/H, 2(cy+.5)/H-1
uniform vec2 zcoef;  // z_clip = a Z + b
out vec2 v_uv;
out float v_z;
out vec3 v_nw;
void main() {
  vec4 pc = cam_from_object * vec4(pos, 1.0);
  float z = pc.z;
  gl_Position = vec4(proj.x * pc.x + proj.y * z, proj.z * pc.y + proj.w * z, zcoef.x * z + zcoef.y, z);
  v_uv = uv;
  v_z = z;
  v_nw = world_from_object_rot * nrm;
})";

const char* kMeshFs = R"(#version 330 core
in vec2 v_uv;
in float v_z;
in vec3 v_nw;
uniform sampler2D tex;
uniform float light;
uniform int lit;
uniform vec3 sun;
uniform int object_id;
layout(location = 0) out vec4 color;
layout(location = 1) out float depth;
layout(location = 2) out int oid;
void main() {
  vec3 c = texture(tex, v_uv).rgb * light;
  if (lit == 1) c *= 0.55 + 0.45 * max(dot(normalize(v_nw), sun), 0.0);
  color = vec4(clamp(c, 0.0, 1.0), 1.0);
  depth = v_z;
  oid = object_id;
})";

const char* kPrimVs = R"(#version 330 core
layout(location = 0) in vec3 pos;
layout(location = 1) in vec3 col;
uniform mat4 cam_from_object;
uniform vec4 proj;
uniform vec2 zcoef;
uniform float point_size;
out vec3 v_col;
out float v_z;
void main() {
  vec4 pc = cam_from_object * vec4(pos, 1.0);
  float z = pc.z;
  gl_Position = vec4(proj.x * pc.x + proj.y * z, proj.z * pc.y + proj.w * z, zcoef.x * z + zcoef.y, z);
  gl_PointSize = point_size;
  v_col = col;
  v_z = z;
})";

const char* kPrimFs = R"(#version 330 core
in vec3 v_col;
in float v_z;
layout(location = 0) out vec4 color;
layout(location = 1) out float depth;
layout(location = 2) out int oid;
void main() {
  color = vec4(v_col, 1.0);
  depth = v_z;
  oid = -1;
})";

struct MeshGpu {
  GLuint vao = 0, vbo[3] = {0, 0, 0}, ebo = 0;
  GLsizei count = 0;
  int texture = 0;
  float light = 1.0f;
  bool lit = false;
  bool visible = true;
  Pose3 world_from_object = Pose3::Identity();
};

struct PrimGpu {
  GLuint vao = 0, vbo[2] = {0, 0};
  GLsizei count = 0;
  GLenum mode = GL_POINTS;
  float size = 1.0f;
};

class OsmesaRenderer : public Renderer {
 public:
  ~OsmesaRenderer() override {
    if (ctx_) {
      MakeCurrent();
      ClearScene();
      for (GLuint t : textures_) glDeleteTextures(1, &t);
      DeleteTargets();
      glDeleteProgram(mesh_prog_);
      glDeleteProgram(prim_prog_);
      OSMesaDestroyContext(ctx_);
    }
  }

  Status Init() {
    const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 24,
                           OSMESA_PROFILE, OSMESA_COMPAT_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION, 3, OSMESA_CONTEXT_MINOR_VERSION, 3, 0};
    ctx_ = OSMesaCreateContextAttribs(attribs, nullptr);
    if (!ctx_) return Unimplemented("OSMesa: cannot create an OpenGL 3.3 context");
    if (!MakeCurrent()) return Unimplemented("OSMesa: cannot make the context current");
    MOVEDEPTH_ASSIGN_OR_RETURN(mesh_prog_, Program(kMeshVs, kMeshFs));
    MOVEDEPTH_ASSIGN_OR_RETURN(prim_prog_, Program(kPrimVs, kPrimFs));
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LESS);
    glDisable(GL_CULL_FACE);
    glEnable(GL_PROGRAM_POINT_SIZE);
    glDisable(GL_DITHER);
    glDisable(GL_MULTISAMPLE);
    return Status::Ok();
  }

  Result<int> AddTexture(const cv::Mat& bgr) override {
    if (bgr.empty() || bgr.type() != CV_8UC3) return InvalidArgument("texture must be CV_8UC3");
    MakeCurrent();
    cv::Mat img = bgr.isContinuous() ? bgr : bgr.clone();
    GLuint t = 0;
    glGenTextures(1, &t);
    glBindTexture(GL_TEXTURE_2D, t);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, img.cols, img.rows, 0, GL_BGR, GL_UNSIGNED_BYTE, img.data);
    glGenerateMipmap(GL_TEXTURE_2D);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_REPEAT);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_REPEAT);
    glTexParameterf(GL_TEXTURE_2D, GL_TEXTURE_MAX_ANISOTROPY, 8.0f);
    glGetError();  // anisotropy is optional
    textures_.push_back(t);
    return static_cast<int>(textures_.size()) - 1;
  }

  Result<int> AddMesh(const Mesh& mesh, int texture_id, float light) override {
    if (texture_id < 0 || texture_id >= static_cast<int>(textures_.size())) {
      return InvalidArgument("AddMesh: unknown texture id " + std::to_string(texture_id));
    }
    if (mesh.uvs.size() != mesh.positions.size() ||
        (!mesh.normals.empty() && mesh.normals.size() != mesh.positions.size()) ||
        mesh.indices.size() % 3 != 0) {
      return InvalidArgument("AddMesh: positions, uvs, normals and indices do not match");
    }
    for (uint32_t i : mesh.indices) {
      if (i >= mesh.positions.size()) return InvalidArgument("AddMesh: index out of range");
    }
    MakeCurrent();
    MeshGpu m;
    m.texture = texture_id;
    m.light = light;
    m.lit = !mesh.normals.empty();
    m.count = static_cast<GLsizei>(mesh.indices.size());
    glGenVertexArrays(1, &m.vao);
    glBindVertexArray(m.vao);
    glGenBuffers(3, m.vbo);
    Upload(m.vbo[0], 0, 3, mesh.positions.data(), mesh.positions.size() * sizeof(Eigen::Vector3f));
    Upload(m.vbo[1], 1, 2, mesh.uvs.data(), mesh.uvs.size() * sizeof(Eigen::Vector2f));
    if (m.lit) {
      Upload(m.vbo[2], 2, 3, mesh.normals.data(), mesh.normals.size() * sizeof(Eigen::Vector3f));
    } else {
      glVertexAttrib3f(2, 0.f, 0.f, 1.f);
    }
    glGenBuffers(1, &m.ebo);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, m.ebo);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, mesh.indices.size() * sizeof(uint32_t),
                 mesh.indices.data(), GL_STATIC_DRAW);
    glBindVertexArray(0);
    const int id = next_mesh_id_++;
    meshes_[id] = m;
    return id;
  }

  Status SetMeshPose(int id, const Pose3& world_from_object) override {
    auto it = meshes_.find(id);
    if (it == meshes_.end()) return InvalidArgument("unknown mesh id " + std::to_string(id));
    it->second.world_from_object = world_from_object;
    return Status::Ok();
  }

  Status SetMeshVisible(int id, bool visible) override {
    auto it = meshes_.find(id);
    if (it == meshes_.end()) return InvalidArgument("unknown mesh id " + std::to_string(id));
    it->second.visible = visible;
    return Status::Ok();
  }

  Result<int> AddPoints(const std::vector<Eigen::Vector3f>& points,
                        const std::vector<cv::Vec3b>& colors, float size_px) override {
    if (points.size() != colors.size()) return InvalidArgument("AddPoints: one colour per point");
    std::vector<Eigen::Vector3f> c;
    c.reserve(colors.size());
    for (const cv::Vec3b& b : colors) c.emplace_back(b[2] / 255.f, b[1] / 255.f, b[0] / 255.f);
    return AddPrim(points, c, GL_POINTS, size_px);
  }

  Result<int> AddPolyline(const std::vector<Eigen::Vector3f>& points, cv::Vec3b color,
                          float width_px) override {
    std::vector<Eigen::Vector3f> c(points.size(),
                                   Eigen::Vector3f(color[2] / 255.f, color[1] / 255.f, color[0] / 255.f));
    return AddPrim(points, c, GL_LINE_STRIP, width_px);
  }

  void ClearScene() override {
    MakeCurrent();
    for (auto& kv : meshes_) {
      glDeleteVertexArrays(1, &kv.second.vao);
      glDeleteBuffers(3, kv.second.vbo);
      glDeleteBuffers(1, &kv.second.ebo);
    }
    meshes_.clear();
    for (PrimGpu& p : prims_) {
      glDeleteVertexArrays(1, &p.vao);
      glDeleteBuffers(2, p.vbo);
    }
    prims_.clear();
  }

  void SetBackground(cv::Vec3b bgr) override { background_ = bgr; }

  Result<RenderOutput> Render(const RenderCamera& cam) override {
    const Intrinsics& k = cam.intrinsics;
    MOVEDEPTH_RETURN_IF_ERROR(k.Validate());
    if (!(cam.near_m > 0 && cam.far_m > cam.near_m)) {
      return InvalidArgument("render camera needs 0 < near_m < far_m");
    }
    MakeCurrent();
    MOVEDEPTH_RETURN_IF_ERROR(EnsureTargets(k.width, k.height));
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
    glViewport(0, 0, k.width, k.height);
    const float bg[4] = {background_[2] / 255.f, background_[1] / 255.f, background_[0] / 255.f, 1.f};
    const float zero[4] = {0, 0, 0, 0};
    const int minus_one[4] = {-1, -1, -1, -1};
    glClearBufferfv(GL_COLOR, 0, bg);
    glClearBufferfv(GL_COLOR, 1, zero);
    glClearBufferiv(GL_COLOR, 2, minus_one);
    glClearBufferfi(GL_DEPTH_STENCIL, 0, 1.0f, 0);

    // Window x = u + 0.5 (pixel centres); GL's bottom row is image row 0, so rows read back in
    // image order (and triangle winding flips, which is harmless without culling).
    const float proj[4] = {static_cast<float>(2.0 * k.fx / k.width),
                           static_cast<float>(2.0 * (k.cx + 0.5) / k.width - 1.0),
                           static_cast<float>(2.0 * k.fy / k.height),
                           static_cast<float>(2.0 * (k.cy + 0.5) / k.height - 1.0)};
    const double n = cam.near_m, f = cam.far_m;
    const float zc[2] = {static_cast<float>((f + n) / (f - n)), static_cast<float>(-2.0 * f * n / (f - n))};

    glUseProgram(mesh_prog_);
    glUniform4fv(Loc(mesh_prog_, "proj"), 1, proj);
    glUniform2fv(Loc(mesh_prog_, "zcoef"), 1, zc);
    const Eigen::Vector3f sun = Eigen::Vector3f(0.3f, -0.4f, 0.87f).normalized();
    glUniform3fv(Loc(mesh_prog_, "sun"), 1, sun.data());
    glUniform1i(Loc(mesh_prog_, "tex"), 0);
    glActiveTexture(GL_TEXTURE0);
    for (const auto& [id, m] : meshes_) {
      if (!m.visible) continue;
      const Eigen::Matrix4f cam_from_object = (cam.cam_from_world * m.world_from_object).matrix().cast<float>();
      const Eigen::Matrix3f rot = m.world_from_object.linear().cast<float>();
      glUniformMatrix4fv(Loc(mesh_prog_, "cam_from_object"), 1, GL_FALSE, cam_from_object.data());
      glUniformMatrix3fv(Loc(mesh_prog_, "world_from_object_rot"), 1, GL_FALSE, rot.data());
      glUniform1f(Loc(mesh_prog_, "light"), m.light);
      glUniform1i(Loc(mesh_prog_, "lit"), m.lit ? 1 : 0);
      glUniform1i(Loc(mesh_prog_, "object_id"), id);
      glBindTexture(GL_TEXTURE_2D, textures_[m.texture]);
      glBindVertexArray(m.vao);
      glDrawElements(GL_TRIANGLES, m.count, GL_UNSIGNED_INT, nullptr);
    }
    if (!prims_.empty()) {
      glUseProgram(prim_prog_);
      glUniform4fv(Loc(prim_prog_, "proj"), 1, proj);
      glUniform2fv(Loc(prim_prog_, "zcoef"), 1, zc);
      const Eigen::Matrix4f cam_from_world = cam.cam_from_world.matrix().cast<float>();
      glUniformMatrix4fv(Loc(prim_prog_, "cam_from_object"), 1, GL_FALSE, cam_from_world.data());
      for (const PrimGpu& p : prims_) {
        glUniform1f(Loc(prim_prog_, "point_size"), p.size);
        if (p.mode == GL_LINE_STRIP) glLineWidth(p.size);
        glBindVertexArray(p.vao);
        glDrawArrays(p.mode, 0, p.count);
      }
    }
    glBindVertexArray(0);

    RenderOutput out;
    out.color.create(k.height, k.width, CV_8UC3);
    out.depth_m.create(k.height, k.width, CV_32F);
    out.object_id.create(k.height, k.width, CV_32S);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadBuffer(GL_COLOR_ATTACHMENT0);
    glReadPixels(0, 0, k.width, k.height, GL_BGR, GL_UNSIGNED_BYTE, out.color.data);
    glReadBuffer(GL_COLOR_ATTACHMENT1);
    glReadPixels(0, 0, k.width, k.height, GL_RED, GL_FLOAT, out.depth_m.data);
    glReadBuffer(GL_COLOR_ATTACHMENT2);
    glReadPixels(0, 0, k.width, k.height, GL_RED_INTEGER, GL_INT, out.object_id.data);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    const GLenum err = glGetError();
    if (err != GL_NO_ERROR) return IoError("OpenGL error " + std::to_string(err) + " while rendering");
    return out;
  }

 private:
  bool MakeCurrent() { return OSMesaMakeCurrent(ctx_, dummy_, GL_UNSIGNED_BYTE, 1, 1) == GL_TRUE; }

  static GLint Loc(GLuint prog, const char* name) { return glGetUniformLocation(prog, name); }

  static void Upload(GLuint vbo, GLuint attr, int size, const void* data, size_t bytes) {
    glBindBuffer(GL_ARRAY_BUFFER, vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(bytes), data, GL_STATIC_DRAW);
    glEnableVertexAttribArray(attr);
    glVertexAttribPointer(attr, size, GL_FLOAT, GL_FALSE, 0, nullptr);
  }

  Result<int> AddPrim(const std::vector<Eigen::Vector3f>& pts, const std::vector<Eigen::Vector3f>& cols,
                      GLenum mode, float size) {
    if (!(size > 0)) return InvalidArgument("point size / line width must be positive");
    MakeCurrent();
    PrimGpu p;
    p.mode = mode;
    p.size = size;
    p.count = static_cast<GLsizei>(pts.size());
    glGenVertexArrays(1, &p.vao);
    glBindVertexArray(p.vao);
    glGenBuffers(2, p.vbo);
    Upload(p.vbo[0], 0, 3, pts.data(), pts.size() * sizeof(Eigen::Vector3f));
    Upload(p.vbo[1], 1, 3, cols.data(), cols.size() * sizeof(Eigen::Vector3f));
    glBindVertexArray(0);
    prims_.push_back(p);
    return static_cast<int>(prims_.size()) - 1;
  }

  static Result<GLuint> Compile(GLenum type, const char* src) {
    GLuint s = glCreateShader(type);
    glShaderSource(s, 1, &src, nullptr);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
      char log[2048];
      glGetShaderInfoLog(s, sizeof(log), nullptr, log);
      glDeleteShader(s);
      return Unimplemented(std::string("OSMesa: shader does not compile: ") + log);
    }
    return s;
  }

  static Result<GLuint> Program(const char* vs, const char* fs) {
    MOVEDEPTH_ASSIGN_OR_RETURN(GLuint v, Compile(GL_VERTEX_SHADER, vs));
    MOVEDEPTH_ASSIGN_OR_RETURN(GLuint f, Compile(GL_FRAGMENT_SHADER, fs));
    GLuint p = glCreateProgram();
    glAttachShader(p, v);
    glAttachShader(p, f);
    glLinkProgram(p);
    glDeleteShader(v);
    glDeleteShader(f);
    GLint ok = 0;
    glGetProgramiv(p, GL_LINK_STATUS, &ok);
    if (!ok) {
      char log[2048];
      glGetProgramInfoLog(p, sizeof(log), nullptr, log);
      return Unimplemented(std::string("OSMesa: shader program does not link: ") + log);
    }
    return p;
  }

  void DeleteTargets() {
    if (fbo_) glDeleteFramebuffers(1, &fbo_);
    if (rb_[0]) glDeleteRenderbuffers(4, rb_);
    fbo_ = 0;
    for (GLuint& r : rb_) r = 0;
  }

  Status EnsureTargets(int w, int h) {
    if (fbo_ && w == width_ && h == height_) return Status::Ok();
    DeleteTargets();
    glGenFramebuffers(1, &fbo_);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
    glGenRenderbuffers(4, rb_);
    const GLenum formats[4] = {GL_RGBA8, GL_R32F, GL_R32I, GL_DEPTH32F_STENCIL8};
    const GLenum points[4] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1, GL_COLOR_ATTACHMENT2,
                              GL_DEPTH_STENCIL_ATTACHMENT};
    for (int i = 0; i < 4; ++i) {
      glBindRenderbuffer(GL_RENDERBUFFER, rb_[i]);
      glRenderbufferStorage(GL_RENDERBUFFER, formats[i], w, h);
      glFramebufferRenderbuffer(GL_FRAMEBUFFER, points[i], GL_RENDERBUFFER, rb_[i]);
    }
    const GLenum draw[3] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1, GL_COLOR_ATTACHMENT2};
    glDrawBuffers(3, draw);
    const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    if (status != GL_FRAMEBUFFER_COMPLETE) {
      DeleteTargets();
      return Unimplemented("OSMesa: render target " + std::to_string(w) + "x" + std::to_string(h) +
                           " is not supported (framebuffer status " + std::to_string(status) + ")");
    }
    width_ = w;
    height_ = h;
    return Status::Ok();
  }

  OSMesaContext ctx_ = nullptr;
  unsigned char dummy_[4] = {0, 0, 0, 0};
  GLuint mesh_prog_ = 0, prim_prog_ = 0;
  GLuint fbo_ = 0, rb_[4] = {0, 0, 0, 0};
  int width_ = 0, height_ = 0;
  std::vector<GLuint> textures_;
  std::map<int, MeshGpu> meshes_;
  std::vector<PrimGpu> prims_;
  int next_mesh_id_ = 0;
  cv::Vec3b background_{0, 0, 0};
};

}  // namespace

Result<std::unique_ptr<Renderer>> CreateOsmesaRenderer() {
  auto r = std::make_unique<OsmesaRenderer>();
  MOVEDEPTH_RETURN_IF_ERROR(r->Init());
  return std::unique_ptr<Renderer>(std::move(r));
}

}  // namespace movedepth
