# Flow style and quoted strings; r_break "unbreakable"; dt just under the 2/sqrt(6) limit.
{name: "flow", geometry: {nx: 8, block_rows: 3}, material: {r_break: {block: unbreakable}},
 time: {dt: 0.8, duration: 1}}
