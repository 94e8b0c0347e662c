# Flow style and quoted strings; r_break "unbreakable"; dt just u]nder the 2/sqrt(6) limit.
{name: "flow", geometry: {n                                             ock: u~breakable}},
 time: {dt: 0.8, duration: 1}}
