# Re-planning in the lockstep: two vehicles, an uncharted sphere on the leader's straight
# path, a forward-looking sonar; the leader re-plans around it and the follower flies the
# detour on its translate. About 90 s simulated.
name: replan-uncharted
bounds: {min: [0, 0, 0], max: [200, 120, 60]}
safety_distance: 5.0
obstacles:
  - {center: [80, 40, 20], radius: 6, known: false}
goal: [150, 40, 20]
vehicles:
  - {name: auv0, start: [10, 40, 20]}
  - {name: auv1, start: [10, 60, 20], offset: [0, 20, 0]}
formation: {range: 200.0, speed: 1.5}
comms: {model: bernoulli, dropout: 0.0, delay: 0.2, period: 0.5}
timing: {dt: 0.1, max_time: 300.0}
sonar: {range: 120.0, fov: [130.0, 20.0], rate: 2.0}
replan: {enabled: true, budget: 2.0}
reactive: {enabled: true}
