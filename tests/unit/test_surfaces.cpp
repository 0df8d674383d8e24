// Surface shading with known answers: Lambert under the sun, shadows,
// textures, vertex colours, and hard cases for the surface pass.
#include <gtest/gtest.h>

#include "nimbus/engine/components.h"
#include "nimbus/engine/primitives.h"
#include "test_support.h"

namespace nimbus {
namespace {

// Camera high above looking straight down at a large plane.
Registry topDownScene(const vec3& sunDir, float sunIntensity, const vec4& albedo) {
  Registry r;
  const Entity cam = r.create();
  r.emplace<Transform>(cam, Transform{vec3(0, 20, 0), lookAtRotation(vec3(0, 20, 0), vec3(0, 0, 0.001f)), vec3(1)});
  r.emplace<Camera>(cam, Camera{30.0f, 0.1f, 100.0f});
  const Entity sun = r.create();
  r.emplace<Sun>(sun, Sun{glm::normalize(sunDir), vec3(1.0f), sunIntensity, 0.53f});
  const Entity plane = r.create();
  r.emplace<Transform>(plane, Transform{vec3(0), quat(1, 0, 0, 0), vec3(200.0f)});
  r.emplace<Mesh>(plane, Mesh{makePlaneMesh(albedo, 4)});
  return r;
}

TEST(Surfaces, LambertUnderTheSun) {
  const vec3 sunDir(0.3f, 0.8f, 0.1f);
  const vec4 albedo(0.5f, 0.25f, 0.75f, 1.0f);
  Engine engine(topDownScene(sunDir, 2.0f, albedo));  // no sky: black ambient
  const FrameImage img = test::renderFrame(engine, 32, 32, 0.0);
  const float cosTheta = glm::normalize(sunDir).y;
  const vec3 expected = vec3(albedo) * 2.0f * cosTheta / kPi;
  for (const vec3& c : img.color) {
    EXPECT_NEAR(c.r, expected.r, 1e-5f);
    EXPECT_NEAR(c.g, expected.g, 1e-5f);
    EXPECT_NEAR(c.b, expected.b, 1e-5f);
  }
  EXPECT_NEAR(img.depth[16 * 32 + 16], 20.0f, 0.05f);
}

TEST(Surfaces, ShadowOfABlocker) {
  Registry r = topDownScene(vec3(0, 1, 0), 3.0f, vec4(1.0f));
  const Entity blocker = r.create();  // a box hovering over the centre, sun straight above
  r.emplace<Transform>(blocker, Transform{vec3(0, 5, 0), quat(1, 0, 0, 0), vec3(20.0f, 0.5f, 20.0f)});
  r.emplace<Mesh>(blocker, Mesh{makeBoxMesh(vec4(1.0f))});
  // Camera below the blocker looking down, so it sees the shadowed floor.
  Transform& cam = r.get<Transform>(r.view<Camera>().front());
  cam.position = vec3(0, 3, 0);
  cam.rotation = lookAtRotation(cam.position, vec3(0, 0, 0.001f));
  Engine engine(std::move(r));
  const FrameImage lit = test::renderFrame(engine, 16, 16, 0.0);
  for (const vec3& c : lit.color) EXPECT_NEAR(c.r, 0.0f, 1e-6f) << "floor under the blocker must be in shadow";
  RenderSettings noShadows;
  noShadows.shadows = false;
  const FrameImage unshadowed = test::renderFrame(engine, 16, 16, 0.0, noShadows);
  for (const vec3& c : unshadowed.color) EXPECT_NEAR(c.r, 3.0f / kPi, 1e-5f);
}

TEST(Surfaces, SkyAmbientAndSkyBackground) {
  Registry r = topDownScene(vec3(0, 1, 0), 0.0f, vec4(0.5f, 0.5f, 0.5f, 1.0f));
  test::addConstantSky(r, vec3(0.4f, 0.5f, 0.6f));
  Engine engine(std::move(r));
  const FrameImage img = test::renderFrame(engine, 8, 8, 0.0);
  // A constant sky of radiance L gives irradiance pi L: radiance albedo * L.
  for (const vec3& c : img.color) {
    EXPECT_NEAR(c.r, 0.2f, 1e-4f);
    EXPECT_NEAR(c.b, 0.3f, 1e-4f);
  }
}

TEST(Surfaces, TextureAndVertexColour) {
  Registry r = topDownScene(vec3(0, 1, 0), kPi, vec4(1.0f));
  auto plane = makePlaneMesh(vec4(1.0f), 1);
  plane->materials[0].baseColorTexture = makeCheckerTexture(vec3(1, 0, 0), vec3(0, 0, 1), 2, 16);
  plane->meshes[0].colors.assign(plane->meshes[0].positions.size(), vec4(0.5f, 1.0f, 1.0f, 1.0f));
  r.get<Mesh>(r.view<Mesh>().front()).asset = plane;
  r.get<Transform>(r.view<Mesh>().front()).scale = vec3(10.0f);  // fills the view, four checker cells
  Engine engine(std::move(r));
  const FrameImage img = test::renderFrame(engine, 64, 64, 0.0);
  // Corners of the image fall in different checker cells: red (halved by the vertex colour) and blue.
  const vec3 a = img.at(8, 8), b = img.at(56, 8);
  const bool aRed = a.r > a.b;
  const vec3 red = aRed ? a : b, blue = aRed ? b : a;
  EXPECT_NEAR(red.r, 0.5f, 1e-3f);
  EXPECT_NEAR(red.b, 0.0f, 1e-3f);
  EXPECT_NEAR(blue.b, 1.0f, 1e-3f);
  EXPECT_NEAR(blue.r, 0.0f, 1e-3f);
}

// glTF's texture transform mirrors the texture in the render (u -> 1 - u),
// and emission is added to the reflected light.
TEST(Surfaces, TextureTransformAndEmission) {
  auto render = [](const glm::mat3& uvTransform, const vec3& emissive, float sun) {
    Registry r = topDownScene(vec3(0, 1, 0), sun, vec4(1.0f));
    auto plane = makePlaneMesh(vec4(1.0f), 1);
    plane->materials[0].baseColorTexture = makeCheckerTexture(vec3(1, 0, 0), vec3(0, 0, 1), 2, 16);
    plane->materials[0].baseColorUvTransform = uvTransform;
    plane->materials[0].emissive = emissive;
    r.get<Mesh>(r.view<Mesh>().front()).asset = plane;
    r.get<Transform>(r.view<Mesh>().front()).scale = vec3(12.0f);  // fills the view
    Engine engine(std::move(r));
    return test::renderFrame(engine, 64, 64, 0.0);
  };
  const FrameImage plain = render(glm::mat3(1.0f), vec3(0.0f), kPi);
  const FrameImage mirrored = render(textureTransform(vec2(1.0f, 0.0f), 0.0f, vec2(-1.0f, 1.0f)), vec3(0.0f), kPi);
  // Left and right swap: each pixel matches its mirror image across the middle column...
  size_t same = 0;
  for (int y = 4; y < 60; y += 8)
    for (int x = 4; x < 60; x += 8) {
      EXPECT_NEAR(mirrored.at(x, y).r, plain.at(63 - x, y).r, 1e-3f) << x << "," << y;
      same += glm::length(mirrored.at(x, y) - plain.at(x, y)) < 1e-3f;
    }
  // ...and not itself (the checker's cells change sides).
  EXPECT_EQ(same, 0u);
  // In the dark, an emissive surface shows its emission alone; under the
  // sun, emission and reflection add.
  const FrameImage dark = render(glm::mat3(1.0f), vec3(0.5f, 1.0f, 2.0f), 0.0f);
  for (float d : dark.depth) ASSERT_TRUE(std::isfinite(d)) << "the plane should fill the view";
  for (const vec3& c : dark.color) EXPECT_EQ(c, vec3(0.5f, 1.0f, 2.0f));
  const FrameImage both = render(glm::mat3(1.0f), vec3(0.5f, 1.0f, 2.0f), kPi);
  for (size_t i = 0; i < both.color.size(); ++i) {
    EXPECT_NEAR(both.color[i].r, plain.color[i].r + 0.5f, 1e-5f);
    EXPECT_NEAR(both.color[i].b, plain.color[i].b + 2.0f, 1e-5f);
  }
}

TEST(Surfaces, EmptySceneShowsSkyAndNoCameraIsAnError) {
  Registry r;
  const Entity cam = r.create();
  r.emplace<Transform>(cam);
  r.emplace<Camera>(cam);
  Sky sky;
  r.emplace<Sky>(r.create(), sky);
  Engine engine(std::move(r));
  const FrameImage img = test::renderFrame(engine, 8, 8, 0.0);
  for (size_t i = 0; i < img.color.size(); ++i) {
    EXPECT_GT(img.color[i].b, 0.0f);
    EXPECT_TRUE(std::isinf(img.depth[i]));
  }

  Engine none{Registry{}};
  Profiler p;
  none.prepareView(FrameTime{}, 8, 8, p);
  FrameDescription f = none.extract(FrameTime{}, 8, 8, p);
  Renderer renderer;
  FrameImage out;
  const Status s = renderer.render(f, out, p);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().format().find("no camera"), std::string::npos);
}

TEST(Surfaces, DegenerateTrianglesAndCameraInsideAMesh) {
  Registry r = topDownScene(vec3(0.2f, 1, 0), 3.0f, vec4(0.7f));
  auto bad = std::make_shared<MeshAsset>();
  TriangleMesh m;
  m.name = "degenerate";
  m.positions = {vec3(0, 1, 0), vec3(0, 1, 0), vec3(0, 1, 0), vec3(-1, 2, 0), vec3(1, 2, 0), vec3(3, 2, 0)};
  m.indices = {0, 1, 2, 3, 4, 5};  // a point and a line: zero-area triangles
  bad->meshes.push_back(m);
  bad->instances.push_back({0, mat4(1.0f)});
  const Entity e = r.create();
  r.emplace<Mesh>(e, Mesh{bad});
  const Entity inside = r.create();  // a box around the camera
  r.emplace<Transform>(inside, Transform{vec3(0, 20, 0), quat(1, 0, 0, 0), vec3(2.0f)});
  r.emplace<Mesh>(inside, Mesh{makeBoxMesh(vec4(0.3f, 0.6f, 0.9f, 1.0f))});
  Engine engine(std::move(r));
  const FrameImage img = test::renderFrame(engine, 16, 16, 0.0);
  for (size_t i = 0; i < img.color.size(); ++i) {
    const vec3 c = img.color[i];
    EXPECT_TRUE(std::isfinite(c.r) && std::isfinite(c.g) && std::isfinite(c.b));
    EXPECT_NEAR(img.depth[i], 1.0f, 0.2f) << "the inside of the box is what the camera sees";
  }
}

}  // namespace
}  // namespace nimbus
