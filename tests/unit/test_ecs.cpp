#include <gtest/gtest.h>

#include <set>

#include "nimbus/engine/ecs.h"
#include "nimbus/engine/systems.h"

namespace nimbus {
namespace {

struct Position {
  static constexpr const char* kName = "position";
  float x = 0;
};
struct Velocity {
  static constexpr const char* kName = "velocity";
  float v = 0;
};
struct Tag {
  static constexpr const char* kName = "tag";
};

// The one-way frame, enforced by types: a view of a const registry hands
// out const components, so code that would mutate through it does not
// compile (the extract phase sees the registry as const). Positive control:
// the same code compiles against a mutable registry, and reading through a
// const view compiles.
template <class R>
concept MutatesThroughView = requires(R& r) { r.template view<Position>().each([](Entity, Position& p) { p.x = 1.0f; }); };
template <class R>
concept ReadsThroughView = requires(R& r) { r.template view<Position>().each([](Entity, const Position&) {}); };
static_assert(MutatesThroughView<Registry>);
static_assert(!MutatesThroughView<const Registry>, "a const registry's view must not hand out mutable components");
static_assert(ReadsThroughView<const Registry>);
static_assert(std::is_same_v<decltype(std::declval<const Registry&>().view<Position>()), ConstView<Position>>);

TEST(Ecs, ConstRegistryViewsAreConst) {
  Registry r;
  r.emplace<Position>(r.create(), Position{2.0f});
  const Registry& cr = r;
  float sum = 0.0f;
  cr.view<Position>().each([&](Entity, const Position& p) { sum += p.x; });
  EXPECT_EQ(sum, 2.0f);
  EXPECT_EQ(cr.view<Position>().count(), 1u);
}

TEST(Ecs, CreateDestroyReuseBumpsGeneration) {
  Registry r;
  const Entity a = r.create();
  const Entity b = r.create();
  EXPECT_NE(a.index, b.index);
  EXPECT_TRUE(r.alive(a));
  r.emplace<Position>(a, Position{1.0f});
  r.destroy(a);
  EXPECT_FALSE(r.alive(a));
  EXPECT_EQ(r.tryGet<Position>(a), nullptr);
  EXPECT_EQ(r.entityCount(), 1u);

  const Entity c = r.create();  // reuses a's slot with a new generation
  EXPECT_EQ(c.index, a.index);
  EXPECT_EQ(c.generation, a.generation + 1);
  EXPECT_TRUE(r.alive(c));
  EXPECT_FALSE(r.alive(a));
  EXPECT_FALSE(r.has<Position>(c)) << "a reused slot must not inherit components";
  r.destroy(a);  // destroying a stale handle is a no-op
  EXPECT_TRUE(r.alive(c));
}

TEST(Ecs, EmplaceGetRemoveReplace) {
  Registry r;
  const Entity e = r.create();
  r.emplace<Position>(e, Position{2.0f});
  EXPECT_FLOAT_EQ(r.get<Position>(e).x, 2.0f);
  r.emplace<Position>(e, Position{3.0f});  // replaces
  EXPECT_FLOAT_EQ(r.get<Position>(e).x, 3.0f);
  EXPECT_EQ(r.count<Position>(), 1u);
  r.remove<Position>(e);
  EXPECT_FALSE(r.has<Position>(e));
  EXPECT_EQ(r.count<Position>(), 0u);
  r.remove<Velocity>(e);  // never stored: fine
}

TEST(EcsDeathTest, GetOnStaleHandleAborts) {
  Registry r;
  const Entity e = r.create();
  r.emplace<Position>(e);
  r.destroy(e);
  EXPECT_DEATH(r.get<Position>(e), "has no position component");
  EXPECT_DEATH(r.emplace<Position>(e), "dead entity");
}

TEST(Ecs, ViewsOverOneTwoThreeTypes) {
  Registry r;
  std::vector<Entity> all;
  for (int i = 0; i < 10; ++i) {
    const Entity e = r.create();
    all.push_back(e);
    r.emplace<Position>(e, Position{float(i)});
    if (i % 2 == 0) r.emplace<Velocity>(e, Velocity{float(i) * 10});
    if (i % 3 == 0) r.emplace<Tag>(e);
  }
  EXPECT_EQ(r.view<Position>().count(), 10u);
  EXPECT_EQ((r.view<Position, Velocity>().count()), 5u);      // 0 2 4 6 8
  EXPECT_EQ((r.view<Position, Velocity, Tag>().count()), 2u); // 0 6
  std::set<int> seen;
  r.view<Position, Velocity, Tag>().each([&](Entity, Position& p, Velocity& v, Tag&) {
    EXPECT_FLOAT_EQ(v.v, p.x * 10);
    seen.insert(int(p.x));
  });
  EXPECT_EQ(seen, (std::set<int>{0, 6}));

  // Writes through a view land in the registry.
  r.view<Velocity>().each([](Entity, Velocity& v) { v.v += 1; });
  EXPECT_FLOAT_EQ(r.get<Velocity>(all[2]).v, 21.0f);

  // Removal keeps the remaining components attached to the right entities.
  r.destroy(all[0]);
  r.remove<Velocity>(all[4]);
  std::set<int> left;
  r.view<Position, Velocity>().each([&](Entity e, Position& p, Velocity& v) {
    EXPECT_EQ(e, all[size_t(p.x)]);
    EXPECT_FLOAT_EQ(v.v, p.x * 10 + 1);
    left.insert(int(p.x));
  });
  EXPECT_EQ(left, (std::set<int>{2, 6, 8}));
  EXPECT_TRUE((r.view<Tag, Velocity>().front() == all[6]));
}

TEST(Ecs, ViewOfNeverStoredTypeIsEmpty) {
  Registry r;
  r.emplace<Position>(r.create());
  EXPECT_TRUE(r.view<Velocity>().empty());
  EXPECT_TRUE((r.view<Position, Velocity>().empty()));
  EXPECT_FALSE(r.view<Position>().empty());
  EXPECT_FALSE((r.view<Position, Velocity>().front().valid()));
}

TEST(Ecs, ComponentNamesAndContext) {
  Registry r;
  const Entity e = r.create();
  r.emplace<Velocity>(e);
  r.emplace<Position>(e);
  const auto names = r.componentNames(e);
  EXPECT_EQ(names.size(), 2u);
  EXPECT_NE(std::find(names.begin(), names.end(), "velocity"), names.end());
  struct Settings {
    int value = 5;
  };
  EXPECT_EQ(r.findContext<Settings>(), nullptr);
  r.context<Settings>().value = 9;
  EXPECT_EQ(r.context<Settings>().value, 9);
  ASSERT_NE(r.findContext<Settings>(), nullptr);
}

TEST(Systems, SkippedWhenViewIsEmptyAndShownAsNotRun) {
  Registry r;
  SystemScheduler s;
  int moveRuns = 0, tagRuns = 0;
  s.add<Position, Velocity>("move", [&](Registry& reg, const FrameTime& t, Profiler&) {
    ++moveRuns;
    reg.view<Position, Velocity>().each([&](Entity, Position& p, Velocity& v) { p.x += v.v * float(t.deltaSeconds); });
  });
  s.add<Tag>("tagged", [&](Registry&, const FrameTime&, Profiler&) { ++tagRuns; });

  const Entity e = r.create();
  r.emplace<Position>(e);  // no Velocity yet: "move" has no work

  Profiler profiler;
  profiler.beginFrame(0, 0.0);
  s.run(r, FrameTime{0, 0.0, 0.5}, profiler);
  profiler.endFrame();
  EXPECT_EQ(moveRuns, 0);
  EXPECT_EQ(tagRuns, 0);
  const FrameProfile& f0 = *profiler.lastFrame();
  ASSERT_NE(f0.find("update/move"), nullptr);
  EXPECT_FALSE(f0.find("update/move")->ran);
  EXPECT_FALSE(f0.find("update/tagged")->ran);
  auto info = s.describe(r);
  EXPECT_FALSE(info[0].wouldRun);
  EXPECT_EQ(info[0].components, (std::vector<std::string>{"position", "velocity"}));

  r.emplace<Velocity>(e, Velocity{2.0f});
  profiler.beginFrame(1, 0.5);
  s.run(r, FrameTime{1, 0.5, 0.5}, profiler);
  profiler.endFrame();
  EXPECT_EQ(moveRuns, 1);
  EXPECT_EQ(tagRuns, 0);
  EXPECT_TRUE(profiler.lastFrame()->find("update/move")->ran);
  EXPECT_FLOAT_EQ(r.get<Position>(e).x, 1.0f);
  const auto stats = profiler.summarize();
  EXPECT_EQ(stats[0].name, "update/move");
  EXPECT_EQ(stats[0].framesRun, 1u);
  EXPECT_EQ(stats[0].framesNotRun, 1u);
}

}  // namespace
}  // namespace nimbus
